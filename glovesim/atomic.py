"""Atomic file writes: a file appears whole under its name or not at all.

The rules of where an output may go (symlinks followed, devices and FIFOs written through,
directories refused, a replaced file's mode kept) are glovesim.outputs'; this module writes.
A temporary file beside the target takes the data and is renamed onto the target on success;
on any failure, Ctrl-C, or SIGTERM/SIGHUP (the command line turns those into exceptions) the
temporary file is removed and the old file is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from glovesim.errors import OutputError
from glovesim.outputs import OutputTarget, descriptor_of, os_error_text, resolve_output

__all__ = ["LiveFile", "atomic_path", "atomic_write", "live_file"]

# Long enough to recognise, short enough that the temporary name stays legal when the
# target's own name is near the file system's limit (255 bytes).
_STEM_CHARS = 40
_SUFFIX_CHARS = 16


def _umask_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def _temporary(folder: Path, target: Path, shown: Path) -> Path:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(
            dir=folder,
            prefix=f".{target.stem[:_STEM_CHARS]}.",
            suffix=target.suffix[:_SUFFIX_CHARS] + ".tmp",
        )
    except OSError as error:
        raise OutputError(f"{shown}: cannot write in {folder}: {os_error_text(error)}") from None
    os.close(fd)
    return Path(tmp)


def _give_mode(tmp: Path, target: OutputTarget) -> None:
    """The replaced file's mode and owner, or (a new file) the mode open() would give."""
    if target.mode is None:
        os.chmod(tmp, _umask_mode())  # mkstemp creates 0600
        return
    if target.uid is not None and target.gid is not None:
        info = os.stat(tmp)
        if (info.st_uid, info.st_gid) != (target.uid, target.gid):
            # Only root (or the owner, for the group) may: otherwise the file becomes ours.
            with contextlib.suppress(OSError):
                os.chown(tmp, target.uid, target.gid)
    os.chmod(tmp, target.mode)


def _open_special(target: Path, mode: str, **kwargs: Any) -> IO[Any]:
    """A device or FIFO by name; /dev/stdout and /dev/fd/N: that very descriptor."""
    descriptor = descriptor_of(target)
    if descriptor is None:
        return open(target, mode, **kwargs)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            stream.flush()  # what was printed before comes first
    return open(descriptor, mode, closefd=False, **kwargs)


def _copy_into(tmp: Path, target: Path, shown: Path) -> None:
    """Write a finished temporary file through to a device or FIFO."""
    try:
        with open(tmp, "rb") as source, _open_special(target, "wb") as sink:
            shutil.copyfileobj(source, sink)
    except OSError as error:
        raise OutputError(f"{shown}: cannot write: {os_error_text(error)}") from None


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path for the output `path`; on success it becomes `path`.

    For writers that want a file name (image and video encoders) rather than a file object.
    The temporary name keeps the target's suffix before '.tmp'."""
    shown = Path(path)
    target = resolve_output(path)
    special = target.kind == "special"
    # A device's folder (/dev) takes no temporary files: use the system's temporary folder.
    folder = Path(tempfile.gettempdir()) if special else target.path.parent
    tmp = _temporary(folder, target.path, shown)
    try:
        _give_mode(tmp, target)
        yield tmp
        if special:
            _copy_into(tmp, target.path, shown)
        else:
            try:
                os.replace(tmp, target.path)
            except OSError as error:
                raise OutputError(f"{shown}: cannot write: {os_error_text(error)}") from None
    finally:
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w", **open_kwargs: Any) -> Iterator[IO[Any]]:
    """Open a temporary file for the output `path`; it becomes `path` on success."""
    if "b" not in mode:
        open_kwargs.setdefault("encoding", "utf-8")
        open_kwargs.setdefault("newline", "")
    with atomic_path(path) as tmp, open(tmp, mode, **open_kwargs) as handle:
        yield handle
        handle.flush()
        os.fsync(handle.fileno())


class LiveFile:
    """A file written and flushed line by line that takes the place of its target only once
    `publish()` is called (glovesim record: at the first frame). Until then the target, if
    any, is untouched; a device or FIFO target is written directly and is 'published' at once.
    """

    def __init__(self, handle: IO[str], tmp: Path | None, target: OutputTarget, shown: Path):
        self.handle = handle
        self.target = target
        self.existed = target.kind != "new"
        self._tmp = tmp
        self._shown = shown

    @property
    def published(self) -> bool:
        return self._tmp is None

    def write_line(self, line: str) -> None:
        """One line, written and flushed at once (a kill loses at most the line being written)."""
        self.handle.write(line + "\n")
        self.handle.flush()

    def publish(self) -> None:
        """Rename the file onto its target; writing goes on into the same open file."""
        if self._tmp is None:
            return
        try:
            os.replace(self._tmp, self.target.path)
        except OSError as error:
            raise OutputError(f"{self._shown}: cannot write: {os_error_text(error)}") from None
        self._tmp = None

    def discard(self) -> None:
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def live_file(path: str | Path) -> Iterator[LiveFile]:
    """A LiveFile for the output `path` (rules of glovesim.outputs). If the block ends (or
    fails, or a signal stops it) before `publish()`, the temporary file is removed."""
    shown = Path(path)
    target = resolve_output(path)
    if target.kind == "special":
        try:
            handle = _open_special(target.path, "w", encoding="utf-8", newline="")
        except OSError as error:
            raise OutputError(f"{shown}: cannot write: {os_error_text(error)}") from None
        with handle:
            yield LiveFile(handle, None, target, shown)
        return
    tmp = _temporary(target.path.parent, target.path, shown)
    live: LiveFile | None = None
    try:
        _give_mode(tmp, target)
        with open(tmp, "w", encoding="utf-8", newline="") as handle:
            live = LiveFile(handle, tmp, target, shown)
            yield live
    finally:
        if live is not None:
            live.discard()
        else:
            tmp.unlink(missing_ok=True)
