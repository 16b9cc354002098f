"""Atomic output: a run's files appear complete, or not at all.

Every command that writes files goes through :class:`OutputDir`. Files are written into a
staging folder beside the destination; only when the command finishes without error are
they moved into place, each with an atomic ``os.replace`` (a Ctrl-C that comes while
they are moved takes effect once they all are). A failure or Ctrl-C part-way leaves the
destination as it was. Long runs that must keep what they logged so far on
Ctrl-C call :meth:`OutputDir.commit` from their interrupt handler.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import tempfile
import threading
from pathlib import Path

from sim.errors import InputError


def check_writable(directory: str | os.PathLike, field: str = "--out",
                   files: tuple[str, ...] = ()) -> Path:
    """Fail early, with a clear message, when ``directory`` cannot be created or written,
    or when one of the ``files`` to be written there exists as something else than a file
    (a folder of that name cannot be replaced by a file).

    The folder, or the nearest of its parents that exists, is tried by creating (and
    removing) a file in it: permission bits alone do not tell (root passes every
    ``os.access`` test, and pseudo and read-only file systems refuse what they allow).
    """
    if not str(directory).strip():
        raise InputError("command line", field, "must name a folder, got an empty string")
    path = Path(directory)
    if path.exists() and not path.is_dir():
        raise InputError("command line", field, f"{path} exists and is not a folder")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError("command line", field, f"cannot create {path}: {parent} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".dwmod-probe-", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise InputError("command line", field,
                         f"cannot write to {parent}: {error.strerror or error}") from None
    _check_targets(path, files, field)
    return path


def _check_targets(directory: Path, files, field: str) -> None:
    """Refuse to write a file where a folder (or a socket, ...) of that name is."""
    for name in files:
        target = directory / name
        if target.exists() and not target.is_file():
            raise InputError("command line", field,
                             f"cannot write {target}: it exists and is not a file")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | os.PathLike, value) -> None:
    """Write ``value`` as indented JSON (:func:`atomic_write_text`), a NaN or an infinity
    as ``null``: Python's ``json`` writes them as ``NaN`` and ``Infinity``, which strict
    parsers (and other languages' JSON readers) refuse."""
    def clean(item):
        if isinstance(item, float):
            return item if math.isfinite(item) else None
        if isinstance(item, dict):
            return {key: clean(entry) for key, entry in item.items()}
        if isinstance(item, (list, tuple)):
            return [clean(entry) for entry in item]
        return item
    atomic_write_text(path, json.dumps(clean(value), indent=2, allow_nan=False) + "\n")


@contextlib.contextmanager
def signals_held(arrived: list | None = None):
    """Hold Ctrl-C and SIGTERM back until the block is done: one that arrives meanwhile
    is noted, and raised as ``KeyboardInterrupt`` when the block ends, or, given a list
    ``arrived``, appended to it and not raised (Python runs signal handlers in the main
    thread only; elsewhere the block runs as it is)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raise_after = arrived is None
    arrived = [] if arrived is None else arrived
    held = (signal.SIGINT, signal.SIGTERM)
    previous = [signal.signal(number, lambda signum, frame: arrived.append(signum))
                for number in held]
    try:
        yield
    finally:
        for number, handler in zip(held, previous):
            # (None: a handler not set from Python, which cannot be set back; the default)
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
    if arrived and raise_after:
        raise KeyboardInterrupt


class OutputDir:
    """A destination folder whose files are staged and then moved into place together.

    Use as a context manager; :meth:`path` gives where to write a file now::

        with OutputDir("runs/reproduce") as out:
            fig.savefig(out.path("fig3.png"))
            atomic_write_text(out.path("results.json"), text)

    ``products`` names every file the command may write there; each is checked at once
    (:func:`check_writable`). On a clean exit the staged files replace those of the same
    name in the destination, and the ``products`` that this run did not write are
    removed: they are an earlier run's (its other strategies, its video), which would
    otherwise sit beside this run's results as if they were part of them. Other files are
    left alone. On an exception nothing in the destination changes and the staging folder
    is removed.
    """

    def __init__(self, directory: str | os.PathLike, field: str = "--out",
                 products: tuple[str, ...] = ()):
        self.directory = check_writable(directory, field, products)
        self._field = field
        self._products = tuple(products)
        self._staging: Path | None = None
        self._created: list[Path] = []     # folders made here, deepest first

    def __enter__(self) -> "OutputDir":
        missing, folder = [], self.directory
        while not folder.exists():
            missing.append(folder)
            folder = folder.parent
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
            self._created = missing
            self._staging = Path(tempfile.mkdtemp(prefix=".staging-", dir=self.directory))
        except OSError as error:  # the folder changed since check_writable
            raise InputError("command line", self._field,
                             f"cannot write to {self.directory}: {error.strerror or error}") from None
        return self

    def path(self, name: str) -> Path:
        """Where to write the file ``name`` (relative to the destination) while staging."""
        if self._staging is None:
            raise RuntimeError("OutputDir.path() used outside its with-block")
        target = self._staging / name
        target.parent.mkdir(parents=True, exist_ok=True)
        return target

    def commit(self) -> list[Path]:
        """Move every staged file into the destination, remove the earlier run's
        ``products`` not written again; return the destination paths."""
        if self._staging is None:
            return []
        staged_files = sorted(p for p in self._staging.rglob("*") if p.is_file())
        names = [str(p.relative_to(self._staging)) for p in staged_files]
        _check_targets(self.directory, names, self._field)   # all, before any is moved
        moved = []
        with signals_held():    # a Ctrl-C arriving now takes effect once every file is in
            for staged, name in zip(staged_files, names):
                final = self.directory / name
                final.parent.mkdir(parents=True, exist_ok=True)
                os.replace(staged, final)
                moved.append(final)
            for name in set(self._products) - set(names):
                (self.directory / name).unlink(missing_ok=True)
        shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        return moved

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.commit()
            except BaseException:
                self._discard()
                raise
        else:
            self._discard()

    def _discard(self) -> None:
        """Remove the staged files, and the folders made for them (a folder the user
        had made, even empty, stays)."""
        if self._staging is None:
            return
        shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
        for folder in self._created:
            try:
                folder.rmdir()          # only if still empty
            except OSError:
                break
