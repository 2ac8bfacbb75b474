"""Output files of the ``pendubot`` commands: atomic writes, run directories, exit codes.

Every file a command writes goes through this module, so that a file is either absent or
complete, whatever happens to the process (an interrupt, a full disk, a file-size limit):

* :func:`atomic_path` yields a temporary file in the *same* directory as the target (names
  start with :data:`TMP_PREFIX`) and ``os.replace``\\ s it onto the target only once the
  writer returned; on any exception the temporary file is removed. A reader thus sees the
  previous file or the new one, never a part of it. :func:`atomic_write_text`,
  :func:`write_json` and :func:`write_csv` are built on it, and so are the model zips of
  :func:`agents.policies.sb3_models.save_agent`.
* :class:`OutputDir` is a command's output directory. Its constructor checks the path before
  any computation (not a file, not under a file, writable, empty unless ``overwrite``);
  entering it creates the directory and writes the run's manifest
  (:data:`MANIFEST_NAME`), which lists every file of the run *before* it is written. With
  ``overwrite`` the files that the previous run's manifest lists are removed first, so one
  directory never mixes two runs; an entry that leaves the directory (absolute, ``..``,
  through a symlinked directory) or names the directory itself (``.``) is never removed.
  While the run is entered it holds an exclusive ``flock`` on :data:`LOCK_NAME` in the
  directory: a second run into it is a :class:`UsageError`. Leaving it records the run's
  status (``complete``, ``interrupted`` or ``failed``) and releases the lock, or removes
  the directory again if the run failed before writing anything.
* :func:`signals_as_interrupt` turns SIGTERM and SIGHUP into ``KeyboardInterrupt``, so that
  they stop a run as Ctrl-C does; :class:`SafePointInterrupt` raises that interrupt only
  where the caller checks for it (a training step's end), never inside a compiled kernel.
* JSON is strict everywhere (:func:`json_safe`): non-finite floats become ``null``.

Exit codes of the command line: :data:`EXIT_OK`, :data:`EXIT_FAILED`, :data:`EXIT_USAGE`,
:data:`EXIT_OUTPUT`, :data:`EXIT_INTERRUPTED` (``docs/cli.md``).
"""

from __future__ import annotations

import contextlib
import csv
import datetime
import fcntl
import io
import json
import math
import os
import shutil
import signal
import tempfile
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_OUTPUT",
    "EXIT_USAGE",
    "LOCK_NAME",
    "MANIFEST_NAME",
    "TMP_PREFIX",
    "OutputDir",
    "RunInUseError",
    "SafePointInterrupt",
    "UsageError",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_file",
    "dumps_json",
    "is_interrupt",
    "json_safe",
    "lock_holder",
    "signals_as_interrupt",
    "write_csv",
    "write_json",
]

#: The command did what was asked.
EXIT_OK = 0
#: The command ran and wrote its outputs, but the result is a failure (``reproduce``: the
#: episode left the admissible region).
EXIT_FAILED = 1
#: A user error (bad option, missing or malformed input file, unusable output path): one
#: line on stderr, nothing computed, nothing written.
EXIT_USAGE = 2
#: An output could not be written (disk full, file-size limit, permissions changed during
#: the run): one line on stderr; the files already written are complete, none is partial.
EXIT_OUTPUT = 3
#: Interrupted (SIGINT, Ctrl-C; also SIGTERM and SIGHUP, :func:`signals_as_interrupt`):
#: 128 + 2, the shell's convention for SIGINT.
EXIT_INTERRUPTED = 130

#: The manifest of a run, inside its output directory.
MANIFEST_NAME = "run_manifest.json"
#: Prefix of the temporary files of :func:`atomic_path`.
TMP_PREFIX = ".pendubot-tmp-"
#: The lock file of a run, inside its output directory: held (``flock``) while it runs.
LOCK_NAME = ".pendubot-lock"
#: Signals that :func:`signals_as_interrupt` turns into ``KeyboardInterrupt``.
INTERRUPT_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class UsageError(ValueError):
    """A user mistake that the command line reports as one line with :data:`EXIT_USAGE`."""


class RunInUseError(UsageError):
    """The output directory's lock is held by another live process (:class:`OutputDir`)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()


# ------------------------------------------------------------------------------ JSON
def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by ``None`` and numpy scalars and arrays made
    plain Python (tuples become lists, mapping keys strings).

    Parameters
    ----------
    obj : any
        Nested dicts, lists, tuples, numbers, strings, numpy scalars or arrays, ``Path``.

    Returns
    -------
    any
        Data that ``json.dumps(..., allow_nan=False)`` accepts.
    """
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps_json(data: Any, *, indent: int | None = 2) -> str:
    """Strict JSON text of ``data`` (:func:`json_safe`: no ``Infinity``, no ``NaN``)."""
    return json.dumps(json_safe(data), indent=indent, allow_nan=False)


# --------------------------------------------------------------------- atomic writes
@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path next to ``path``, moved onto ``path`` when the block succeeds.

    The temporary file is created in ``path``'s directory (so that ``os.replace`` is an
    atomic rename on the same file system) with ``path``'s suffix (writers that pick the
    format from it, like matplotlib and ``np.savez``, keep working). If the block raises,
    or the process is interrupted, the temporary file is removed and ``path`` is left as it
    was.

    Parameters
    ----------
    path : str or Path
        The final file; its directory must exist.

    Yields
    ------
    Path
        Where to write.
    """
    path = Path(path)
    fd, name = tempfile.mkstemp(
        prefix=TMP_PREFIX + path.stem + ".", suffix=path.suffix, dir=path.parent
    )
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:  # the data is on disk before the rename makes it visible
            os.fsync(fh.fileno())
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        # name the file: a write() error (EFBIG, ENOSPC) has no file name of its own
        raise OSError(err.errno, f"could not write {path}: {err.strerror or err}") from err
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_path`); return ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_path`); return ``path``."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | Path, data: Any, *, indent: int | None = 2) -> Path:
    """Write ``data`` as strict JSON (:func:`dumps_json`) to ``path`` atomically."""
    return atomic_write_text(path, dumps_json(data, indent=indent) + "\n")


def write_csv(path: str | Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> Path:
    """Write ``rows`` (dicts; missing keys empty, others ignored) as CSV atomically."""
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in columns})
    return atomic_write_text(path, buf.getvalue())


# --------------------------------------------------------------------- path checks
def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_creatable(path: Path, what: str) -> None:
    """``path`` (absent) can be created: its nearest existing ancestor is a writable dir."""
    anc = _nearest_existing(path.parent if path.parent != path else path)
    if not anc.is_dir():
        raise UsageError(f"{what} {path}: {anc} is not a directory")
    if not os.access(anc, os.W_OK | os.X_OK):
        raise UsageError(f"{what} {path}: {anc} is not writable")


def check_output_file(path: str | Path, *, what: str = "output file") -> Path:
    """Check, without writing anything, that ``path`` can be written as a file.

    Parameters
    ----------
    path : str or Path
    what : str
        Names the option in the message (e.g. ``"--json"``).

    Returns
    -------
    Path

    Raises
    ------
    UsageError
        ``path`` is a directory, lies under a file, or its directory is not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{what} {path} is a directory, not a file")
    if path.exists():
        if not os.access(path.parent, os.W_OK | os.X_OK):
            raise UsageError(f"{what} {path}: {path.parent} is not writable")
        return path
    _check_creatable(path, what)
    return path


def _is_ours(name: str) -> bool:
    return name in (MANIFEST_NAME, LOCK_NAME) or name.startswith(TMP_PREFIX)


# ------------------------------------------------------------------------- signals
@contextlib.contextmanager
def signals_as_interrupt(
    signals: Sequence[int] = INTERRUPT_SIGNALS, *, even_if_ignored: bool = False
) -> Iterator[None]:
    """Inside the block, SIGTERM and SIGHUP raise ``KeyboardInterrupt`` as SIGINT does.

    Batch schedulers, ``timeout`` and a closed terminal stop a process with SIGTERM or
    SIGHUP, whose default action kills it at once: no model saved, a manifest left
    ``running``. Turned into the interrupt, they take the Ctrl-C path (save what there is,
    mark the run ``interrupted``, exit :data:`EXIT_INTERRUPTED`). A signal that is ignored
    when the block starts (``nohup`` ignores SIGHUP) stays ignored, unless
    ``even_if_ignored`` (the command line's SIGINT: a shell without job control starts a
    background command with SIGINT ignored, which is no choice of the user's); a signal with
    a handler of its own (Python's for SIGINT) keeps it. Outside the main thread (where
    Python cannot install handlers) nothing changes. The previous handlers are restored when
    the block ends.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    previous = {}
    for sig in signals:
        handler = signal.getsignal(sig)
        if handler == signal.SIG_DFL or (even_if_ignored and handler == signal.SIG_IGN):
            previous[sig] = signal.signal(sig, _interrupt)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _interrupt(signum: int, frame: object) -> None:
    """The handler of :func:`signals_as_interrupt`: the signal raises ``KeyboardInterrupt``."""
    del frame
    raise KeyboardInterrupt(signal.Signals(signum).name)


def is_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` is an interrupt: a ``KeyboardInterrupt``, or the ``SystemError`` that a
    compiled (numba) function raises when the interrupt struck while it called back into
    Python (the ``KeyboardInterrupt`` is then its cause)."""
    seen = 0
    while exc is not None and seen < 8:
        if isinstance(exc, KeyboardInterrupt):
            return True
        if not isinstance(exc, SystemError):
            return False
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False


class SafePointInterrupt:
    """Where an interrupt is raised: only at the points that call :meth:`check`.

    Python raises ``KeyboardInterrupt`` wherever the main thread is when the signal arrives,
    also inside a compiled (numba) kernel that calls back into Python, which then fails
    with a ``SystemError`` that no ``except KeyboardInterrupt`` catches: a Ctrl-C of
    ``pendubot train`` could so lose the model instead of saving it. Inside this block a
    signal whose handler would raise ``KeyboardInterrupt`` (Python's SIGINT handler, or
    :func:`signals_as_interrupt`'s) is only recorded, and :meth:`check` raises it at a point
    where the caller's state is whole (a training step's end). A second signal before that
    raises at once, so that a stuck loop can still be stopped. A signal recorded but not yet raised
    when the block ends is raised there. Other handlers, and ignored signals, are left
    alone; outside the main thread the block changes nothing (and :meth:`check` never
    raises).

    Examples
    --------
    >>> with SafePointInterrupt() as stop:
    ...     for _ in range(3):
    ...         stop.check()
    """

    def __init__(self) -> None:
        self.pending: str | None = None
        self._previous: dict[int, Any] = {}

    def _record(self, signum: int, frame: object) -> None:
        del frame
        name = signal.Signals(signum).name
        if self.pending is not None:
            raise KeyboardInterrupt(name)
        self.pending = name

    def check(self) -> None:
        """Raise ``KeyboardInterrupt`` if a signal was recorded (once: it is then delivered)."""
        name, self.pending = self.pending, None
        if name is not None:
            raise KeyboardInterrupt(name)

    def __enter__(self) -> SafePointInterrupt:
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, *INTERRUPT_SIGNALS):
                handler = signal.getsignal(sig)
                if handler is signal.default_int_handler or handler is _interrupt:
                    self._previous[sig] = signal.signal(sig, self._record)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        if exc_type is None:
            self.check()


# ---------------------------------------------------------------------------- lock
def lock_holder(directory: Path) -> str | None:
    """The pid recorded in ``directory``'s lock file if a live process holds the lock, else
    None (no lock file, or one left by a killed run: ``flock`` ends with its process)."""
    try:
        fd = os.open(directory / LOCK_NAME, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except BlockingIOError:
            return os.read(fd, 32).decode("ascii", "replace").strip() or "?"
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def _in_use(path: Path, holder: str) -> RunInUseError:
    return RunInUseError(
        f"--out {path} is in use by another pendubot run (pid {holder}); wait for it to end, "
        "or choose another --out"
    )


def _take_lock(directory: Path) -> int:
    """Hold ``directory``'s lock: an open file descriptor with an exclusive ``flock``.

    Raises :class:`UsageError` if another process holds it (retried for a moment: a
    concurrent :func:`lock_holder` check holds it shortly too).
    """
    path = directory / LOCK_NAME
    for attempt in range(20):
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 32).decode("ascii", "replace").strip() or "?"
            os.close(fd)
            if attempt >= 4:
                raise _in_use(directory, holder) from None
            time.sleep(0.05)
            continue
        try:  # the previous holder may have removed the file between open and flock
            current = os.stat(path, follow_symlinks=False).st_ino
        except FileNotFoundError:
            current = -1
        if current != os.fstat(fd).st_ino:
            os.close(fd)
            continue
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        return fd
    raise _in_use(directory, "?")  # pragma: no cover - the file kept being replaced


def _release_lock(directory: Path, fd: int) -> None:
    with contextlib.suppress(OSError):
        (directory / LOCK_NAME).unlink()  # while still held: no one locks a stale inode
    os.close(fd)


class OutputDir:
    """The output directory of one command run (see the module docstring).

    Parameters
    ----------
    path : str or Path
        The directory; created (with its parents) when the run is entered.
    command : str
        The command name, recorded in the manifest and used in messages.
    overwrite : bool
        Replace a previous run in ``path``: the files its manifest lists are removed when
        the run is entered. Without it a non-empty ``path`` is a :class:`UsageError`.
    resume : bool
        Continue a previous run of the same ``command`` in ``path`` (``pendubot train
        --resume``): its files stay and stay listed; only temporary files are removed. The
        resumed run takes the lock like any other (one left by a killed run is free: the
        kernel ends a ``flock`` with its process), and is refused if the directory changed
        between the constructor and entering.
    argv : sequence of str, optional
        The command line, recorded in the manifest.

    Raises
    ------
    UsageError
        From the constructor, before anything is computed: ``path`` is a file or lies under
        a file; it (or the ancestor it would be created in) is not writable; another
        process's run holds its lock; it is not empty and ``overwrite`` is false; or, with
        ``overwrite``, it holds files and no manifest (files that no pendubot run claims,
        which are never deleted). From entering: the same checks, repeated under the lock
        (another run may have started in between).

    Examples
    --------
    >>> out = OutputDir(tmp / "run", command="compare")   # checks only  # doctest: +SKIP
    >>> rows = compute()                                                 # doctest: +SKIP
    >>> with out:                                                        # doctest: +SKIP
    ...     out.write_text("summary.md", table)
    """

    def __init__(
        self,
        path: str | Path,
        *,
        command: str,
        overwrite: bool = False,
        argv: Sequence[str] | None = None,
        resume: bool = False,
    ) -> None:
        self.path = Path(path)
        self.command = command
        self.overwrite = bool(overwrite)
        self.resume = bool(resume)
        self.argv = list(argv or [])
        self.files: list[str] = []
        self.status = "new"
        self._created: list[Path] = []
        self._stale: list[str] = []
        self._lock: int | None = None
        self._seen: tuple[int, int] | None = None
        self.check()

    # -- checks (no side effects)
    def check(self) -> None:
        """Re-run the constructor's checks (nothing is written)."""
        p = self.path
        self._stale = []
        if p.exists() and not p.is_dir():
            raise UsageError(f"--out {p} is a file, not a directory")
        if not p.exists():
            _check_creatable(p, "--out")
            return
        if not os.access(p, os.W_OK | os.X_OK):
            raise UsageError(f"--out {p} is not writable")
        holder = lock_holder(p)
        if holder is not None and self._lock is None:
            raise _in_use(p, holder)
        entries = sorted(e.name for e in p.iterdir() if e.name != LOCK_NAME)
        manifest = p / MANIFEST_NAME
        if self.resume:
            self._check_resume(manifest, entries)
            return
        if not entries:
            return
        if not self.overwrite:
            prev = _read_manifest(manifest)
            what = (
                f"a previous {prev.get('command', '?')} run ({prev.get('status', '?')})"
                if prev
                else f"{len(entries)} file(s)"
            )
            raise UsageError(
                f"--out {p} already holds {what}; pass --overwrite to replace it, "
                "or choose another --out"
            )
        prev = _read_manifest(manifest)
        if prev is None:
            raise UsageError(
                f"--out {p} holds {len(entries)} file(s) but no {MANIFEST_NAME}, so it is not a "
                "pendubot run that --overwrite may replace; empty it or choose another --out"
            )
        listed = prev.get("files", [])
        self._stale = [f for f in listed if _stale_target(p, f) is not None]
        self._stale += [e for e in entries if e.startswith(TMP_PREFIX)]

    def _check_resume(self, manifest: Path, entries: list[str]) -> None:
        """``resume``: continue a previous run of the same command, keeping its files.

        The run continues what the directory held when it was constructed (a command reads
        its checkpoint before it enters): under the lock, a manifest that changed since (a
        run that started or ended meanwhile rewrote it) is a :class:`UsageError`.
        """
        seen = _stamp(manifest)
        if self._lock is None:
            self._seen = seen
        elif seen != self._seen:
            raise UsageError(
                f"--out {self.path} changed while this run was being set up (another run "
                "wrote to it); run the command again"
            )
        if not entries:
            return
        prev = _read_manifest(manifest)
        if prev is None or prev.get("command") != self.command:
            what = f"a {prev.get('command', '?')} run" if prev else f"{len(entries)} file(s)"
            raise UsageError(f"--out {self.path} holds {what}, not a {self.command} run to resume")
        self.files = [f for f in prev.get("files", []) if _inside(f)]
        self._stale = [e for e in entries if e.startswith(TMP_PREFIX)]

    # -- the run
    def __enter__(self) -> OutputDir:
        missing = []
        p = self.path
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        self.path.mkdir(parents=True, exist_ok=True)
        self._created = missing  # innermost first
        try:
            self._lock = _take_lock(self.path)
            # again, under the lock: another run may have written here since the constructor
            self.check()
            self._remove_stale()
            self.status = "running"
            self._started = _now()
            self._write_manifest()
        except BaseException:
            self.discard()
            raise
        return self

    def _remove_stale(self) -> None:
        for name in self._stale:
            target = _stale_target(self.path, name)  # again: the tree may have changed
            if target is None:
                continue
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)  # removes links inside it, never what they point to
            else:
                target.unlink(missing_ok=True)  # a symlink: the link, not its target

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.status = "complete"
        elif is_interrupt(exc):
            self.status = "interrupted"
        else:
            self.status = "failed"
        if exc_type is not None and not self.files:
            self.discard()
            return
        try:
            # a failing disk may refuse the manifest too: the files stay complete either way
            with contextlib.suppress(OSError):
                self._write_manifest()
        finally:
            self._unlock()

    def _unlock(self) -> None:
        if self._lock is not None:
            fd, self._lock = self._lock, None
            _release_lock(self.path, fd)

    def discard(self) -> None:
        """Remove the manifest, the lock and the directories this run created, if nothing
        else is in them (a run that failed before its first file leaves nothing behind)."""
        if self._lock is not None and self.status != "new":  # the manifest is this run's
            (self.path / MANIFEST_NAME).unlink(missing_ok=True)
        self._unlock()
        for d in self._created:
            with contextlib.suppress(OSError):
                d.rmdir()

    def temp_path(self, name: str) -> Path:
        """A new, empty temporary file in the directory for a file written in place (a log)
        and moved onto ``name`` later: a unique name, removed by a later ``--overwrite``, and
        the mode of the package's other files (``mkstemp``'s own is 0600)."""
        fd, tmp = tempfile.mkstemp(prefix=TMP_PREFIX, suffix="." + Path(name).name, dir=self.path)
        os.close(fd)
        os.chmod(tmp, _FILE_MODE)
        return Path(tmp)

    def mark(self, status: str) -> None:
        """Set the status recorded in the manifest (e.g. ``"interrupted"``) and write it."""
        self.status = status
        self._write_manifest()

    def _write_manifest(self) -> None:
        data = {
            "command": self.command,
            "argv": self.argv,
            "status": self.status,
            "started": getattr(self, "_started", None),
            "updated": _now(),
            "files": self.files,
        }
        write_json(self.path / MANIFEST_NAME, data, indent=1)

    def register(self, name: str) -> Path:
        """Record ``name`` (relative to the directory) in the manifest; return its path.

        Registered before the file is written, so that a later ``--overwrite`` also removes
        a file whose writing was cut short.
        """
        if not _inside(name) or _is_ours(Path(name).name):
            raise ValueError(f"bad output name {name!r}")
        if name not in self.files:
            self.files.append(name)
            self._write_manifest()
        return self.path / name

    def unregister(self, name: str) -> None:
        """Drop ``name`` from the manifest (once the run removed it: a resumed run's
        checkpoint)."""
        if name in self.files:
            self.files.remove(name)
            self._write_manifest()

    @contextlib.contextmanager
    def file(self, name: str) -> Iterator[Path]:
        """:func:`atomic_path` for ``name`` inside the directory, registered first."""
        target = self.register(name)
        with atomic_path(target) as tmp:
            yield tmp

    def write_text(self, name: str, text: str) -> Path:
        """Write ``text`` to ``name`` atomically."""
        with self.file(name) as tmp:
            tmp.write_text(text, encoding="utf-8")
        return self.path / name

    def write_json(self, name: str, data: Any, *, indent: int | None = 2) -> Path:
        """Write ``data`` as strict JSON to ``name`` atomically."""
        return self.write_text(name, dumps_json(data, indent=indent) + "\n")

    def write_csv(
        self, name: str, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]
    ) -> Path:
        """Write ``rows`` as CSV to ``name`` atomically (see :func:`write_csv`)."""
        target = self.register(name)
        return write_csv(target, rows, columns)

    def savefig(self, name: str, fig: Any, *, dpi: int = 110) -> Path:
        """``fig.savefig`` (a matplotlib ``Figure``) to ``name`` atomically."""
        with self.file(name) as tmp:
            fig.savefig(tmp, dpi=dpi)
        return self.path / name


def _inside(name: object) -> bool:
    """``name`` is a relative path that stays inside its directory and is not the directory
    itself (``"."``, ``"./"`` name it)."""
    if not isinstance(name, str) or not name or os.path.isabs(name):
        return False
    parts = Path(name).parts
    return bool(parts) and ".." not in parts


def _stale_target(root: Path, name: object) -> Path | None:
    """The path that ``--overwrite`` may remove for the manifest entry ``name``, or None.

    None for what is not a file of the run: an absolute path, ``..``, the directory itself
    (``.``), the manifest and the lock, and any entry whose *parent* directories are not
    plain directories inside ``root`` (a symlinked directory: ``link/file`` would remove a
    file outside ``root``). An entry that is itself a symlink is returned: removing it
    removes the link only.
    """
    if not _inside(name) or _is_ours(Path(str(name)).name):
        return None
    parts = Path(str(name)).parts
    parent = root
    for part in parts[:-1]:
        parent = parent / part
        if parent.is_symlink() or not parent.is_dir():
            return None
    return parent / parts[-1]


def _stamp(path: Path) -> tuple[int, int] | None:
    """``path``'s inode and modification time (None if absent): the manifest is replaced
    whole at every write (:func:`atomic_path`), so a write changes its inode."""
    try:
        st = os.stat(path, follow_symlinks=False)
    except OSError:
        return None
    return (st.st_ino, st.st_mtime_ns)


def _read_manifest(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
