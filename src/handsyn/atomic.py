"""Atomic file writes: write to a temporary file in the same folder, then rename.

A crash or an error half-way never leaves a half-written output behind, and an existing file is replaced only
once the new one is complete.

The temporary file is hidden and named after the output and the writer's process id
(``.<name>.handsyn-<pid>-<random><suffix>``). A process stopped by SIGTERM or SIGHUP (whose default action ends it
without running ``finally`` blocks) during a write removes its temporary files first, then dies of the signal as
it would have: while it writes, :func:`atomic_path` installs that handler where the signal has its default action.
A process killed outright (SIGKILL, power loss) cannot remove them, so the next write into the same folder removes
the stale ones, of any output: those whose writer process is no longer alive, and any left unmodified for longer
than :data:`STALE_AFTER_S` (a reused process id). A live process's temporary files are never touched.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from types import FrameType

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "remove_stale_temps",
           "remove_stale_temps_in", "STALE_AFTER_S"]

STALE_AFTER_S = 7 * 24 * 3600.0   # a temp untouched for a week belongs to no live writer, whatever its pid says
_TAG = "handsyn-"
_ANY_TEMP = re.compile(rf"\..+\.{_TAG}(\d+)-[A-Za-z0-9_]+(\.[^.]*)?")   # any output's temp (the suffix optional)
_cleaned: set[str] = set()   # folders cleaned by this process: stale temps there predate it
_live: set[tuple[int, str]] = set()   # (pid, path) of this process's temps not yet renamed or removed
_live_lock = threading.Lock()
_FATAL_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))


def _read_umask() -> int:
    # os.umask can only be read by setting it; do it once at import, before any worker thread creates files
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:   # exists, owned by someone else
        return True
    return True


def remove_stale_temps(path: str | os.PathLike[str], suffix: str | None = None) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` left beside it.

    Only files named as :func:`atomic_path` names them for this output (same name, same suffix) are candidates;
    one is removed when the process id in its name is not alive, or when it was last modified more than
    :data:`STALE_AFTER_S` ago. Returns the removed paths.
    """
    dest = Path(path)
    sfx = suffix if suffix is not None else dest.suffix
    pattern = re.compile(rf"\.{re.escape(dest.name)}\.{_TAG}(\d+)-[A-Za-z0-9_]+{re.escape(sfx)}")
    return _remove_stale(dest.parent, pattern.fullmatch)


def remove_stale_temps_in(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files of :func:`atomic_path`, for any output, that killed writers left in ``folder``.

    A file is a candidate only when named as :func:`atomic_path` names them (``.<name>.handsyn-<pid>-<random>``
    and a suffix); it is removed when that process id is not alive, or when it was last modified more than
    :data:`STALE_AFTER_S` ago. Returns the removed paths.
    """
    return _remove_stale(Path(folder), _ANY_TEMP.fullmatch)


def _remove_stale(folder: Path, match: Callable[[str], re.Match[str] | None]) -> list[Path]:
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except (FileNotFoundError, NotADirectoryError, PermissionError):
        return removed
    now = time.time()
    for e in entries:
        if _TAG not in e.name or not e.name.startswith("."):
            continue
        m = match(e.name)
        if m is None:
            continue
        try:
            if not e.is_file(follow_symlinks=False):
                continue
            if int(m.group(1)) == os.getpid():
                continue            # this process's own: a write in progress (another thread)
            stale = not _pid_alive(int(m.group(1))) or now - e.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S
            if stale:
                os.unlink(e.path)
                removed.append(Path(e.path))
        except FileNotFoundError:   # another process cleaned it first
            continue
    return removed


def _remove_live_and_die(signum: int, frame: FrameType | None) -> None:
    """A fatal signal with its default action: remove this process's temps, then die of the signal as before."""
    pid = os.getpid()
    for owner, tmp in list(_live):
        if owner == pid:     # a forked child has its parent's set: never remove the parent's files
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    signal.signal(signum, signal.SIG_DFL)
    os.kill(pid, signum)


def _signal_cleanup(on: bool) -> None:
    """While a temp is open, SIGTERM / SIGHUP with their default action remove it before the process dies.

    The handler is installed only where the signal has its default action (an application's own handler is left
    alone: it stops cleanly, running the ``finally`` blocks) and only while a write is in progress; only the main
    thread can change handlers, so a write in another thread relies on the next write's cleanup.
    """
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in _FATAL_SIGNALS:
        with contextlib.suppress(ValueError, OSError):
            current = signal.getsignal(sig)
            if on and current is signal.SIG_DFL:
                signal.signal(sig, _remove_live_and_die)
            elif not on and current is _remove_live_and_die:
                signal.signal(sig, signal.SIG_DFL)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``, on error removed.

    Parameters
    ----------
    path : path-like
        Final destination. Its folder is created if missing.
    suffix : str, optional
        Suffix of the temporary file (defaults to ``path``'s suffix, so writers that pick a format by
        extension still work).

    Notes
    -----
    The first write into a folder in a process also removes the stale temporaries that killed writers left there
    (:func:`remove_stale_temps_in`); SIGTERM and SIGHUP, when they have their default action, remove this
    process's temporaries before it dies.
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    sfx = suffix if suffix is not None else dest.suffix
    folder = str(dest.parent.resolve())
    if folder not in _cleaned:
        remove_stale_temps_in(dest.parent)
        _cleaned.add(folder)
    _signal_cleanup(True)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.{_TAG}{os.getpid()}-", suffix=sfx, dir=dest.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    entry = (os.getpid(), tmp)
    with _live_lock:
        _live.add(entry)
    try:
        # mkstemp creates 0600 files; give the output the permissions a plain open() would (honour the umask)
        os.chmod(tmp_path, 0o666 & ~_UMASK)
        yield tmp_path
        os.replace(tmp_path, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise
    finally:
        with _live_lock:
            _live.discard(entry)
            idle = not _live
        if idle:
            _signal_cleanup(False)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
