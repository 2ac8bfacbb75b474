"""The generated tables of the docs, one module per page that holds them (``expert``:
``docs/expert.md``, ``performance``, ``comparison``, ``robustness``, ``rl``, ``notebooks``,
``readme``: ``README.md``, ``sweep``: the sweep section of ``docs/rl.md``).

Each module defines ``TABLES`` (cheap: name -> a function returning the table) and/or
``SLOW_TABLES`` (name -> :class:`~benchmarks.tables.common.SlowTable`) and/or ``RESULTS_TABLES``
(name -> :class:`~benchmarks.tables.common.ResultsTable`); which file each
block stands in is :data:`benchmarks.regenerate_docs.WHERE`, the one place to change when a
block moves to another page.
"""
