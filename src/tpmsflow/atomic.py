"""Files that appear whole or not at all, with the permissions the user's umask gives.

Every result, checkpoint and dump is written to a temporary file beside its final name, flushed
to disk, then renamed over it (:func:`os.replace` is atomic on one file system): a reader, a
second sweep or Snakemake never sees half a file under the final name, and a write that fails
(disk full, quota, a kill) leaves the previous file, if any, as it was.

``tempfile.mkstemp`` creates its file mode 0600 whatever the umask; :func:`temp_beside` gives it
the mode an ordinary ``open`` would (0666 less the umask), so colleagues in the group can read
the results when the umask says so.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def umask() -> int:
    """The process's umask (read without changing it where the system tells it)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # elsewhere: set and restore (not thread-safe, but only read here)
    os.umask(mask)
    return mask


def temp_beside(path: str | os.PathLike) -> Path:
    """An empty temporary file in ``path``'s folder (created if needed), named after ``path``
    (``.<name>.<random>.tmp``, hidden), with mode 0666 less the umask."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~umask())
    finally:
        os.close(fd)
    return Path(tmp)


def leftovers(path: str | os.PathLike) -> list[Path]:
    """Temporary files of earlier writes of ``path`` that never finished (a kill -9, a power
    loss): ``.<name>.*.tmp`` beside it. Only the one writer of ``path`` may remove them."""
    path = Path(path)
    return sorted(path.parent.glob(f".{path.name}.*.tmp")) if path.parent.is_dir() else []


def fsync(path: str | os.PathLike) -> None:
    """Flush ``path``'s data to disk (a full disk shows here, not after the rename)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def commit(tmp: str | os.PathLike, path: str | os.PathLike) -> Path:
    """Flush ``tmp`` and rename it to ``path``; then flush the folder, so the rename survives a crash."""
    fsync(tmp)
    os.replace(tmp, path)
    with contextlib.suppress(OSError):  # some file systems cannot open or sync a folder
        fd = os.open(Path(path).parent, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    return Path(path)


@contextlib.contextmanager
def writing(path: str | os.PathLike):
    """``with writing(path) as tmp:`` write ``tmp``; on leaving the block it becomes ``path``.

    On any error (the block's or the flush's) the temporary file is removed, ``path`` is left as it
    was, and an :class:`OSError` is re-raised with a message naming ``path``.
    """
    path = Path(path)
    tmp = temp_beside(path)
    try:
        yield tmp
        commit(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(exc, OSError) and not isinstance(exc, WriteError):
            raise WriteError(path, exc) from exc
        raise


class WriteError(OSError):
    """Writing ``path`` failed (disk full, quota, permissions): nothing was put under its name."""

    def __init__(self, path, cause):
        super().__init__(
            getattr(cause, "errno", None),
            f"could not write {path}: {cause}. Nothing was written under that name (a previous "
            f"file there is unchanged); free space or fix the folder's permissions, then run again",
        )
        self.path = Path(path)
