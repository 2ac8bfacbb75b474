"""The benchmarks and studies of the repository, and the generator of the docs' tables.

Not part of the installed package: run them from a checkout as modules, e.g.
``python -m benchmarks.bench_vector`` or ``python -m benchmarks.regenerate_docs --check``.
Every benchmark stamps and writes its results with :mod:`benchmarks.provenance`; the docs'
tables are defined in :mod:`benchmarks.tables` and written by
:mod:`benchmarks.regenerate_docs`.
"""
