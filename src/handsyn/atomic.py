"""Atomic file writes: write to a temporary file in the same folder, then rename.

A crash or an error half-way never leaves a half-written output behind, and an existing file is replaced only
once the new one is complete.

The temporary file is hidden and named after the output and the writer's process id
(``.<name>.handsyn-<pid>-<random><suffix>``). A process killed outright (SIGKILL, power loss) cannot remove it, so
the next write of the same output removes the stale ones: those whose writer process is no longer alive, and any
left unmodified for longer than :data:`STALE_AFTER_S` (a reused process id).
"""
from __future__ import annotations

import contextlib
import os
import re
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "remove_stale_temps", "STALE_AFTER_S"]

STALE_AFTER_S = 7 * 24 * 3600.0   # a temp untouched for a week belongs to no live writer, whatever its pid says
_TAG = "handsyn-"
_cleaned: set[tuple[str, str]] = set()   # (folder, name) cleaned by this process: stale temps predate it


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
    prefix = f".{dest.name}.{_TAG}"
    removed = []
    try:
        entries = list(os.scandir(dest.parent))
    except FileNotFoundError:
        return removed
    now = time.time()
    for e in entries:
        if not e.name.startswith(prefix):
            continue
        m = pattern.fullmatch(e.name)
        if m is None:
            continue
        try:
            if not e.is_file(follow_symlinks=False):
                continue
            stale = not _pid_alive(int(m.group(1))) or now - e.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S
            if stale:
                os.unlink(e.path)
                removed.append(Path(e.path))
        except FileNotFoundError:   # another process cleaned it first
            continue
    return removed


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
    The first write of an output in a process also removes stale temporaries of the same output left by
    killed writers (:func:`remove_stale_temps`).
    """
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    sfx = suffix if suffix is not None else dest.suffix
    key = (str(dest.parent.resolve()), dest.name + "\0" + sfx)
    if key not in _cleaned:
        remove_stale_temps(dest, sfx)
        _cleaned.add(key)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.{_TAG}{os.getpid()}-", suffix=sfx, dir=dest.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates 0600 files; give the output the permissions a plain open() would (honour the umask)
    os.chmod(tmp_path, 0o666 & ~_UMASK)
    try:
        yield tmp_path
        os.replace(tmp_path, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
