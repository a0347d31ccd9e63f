"""Where an output may go: the rules every command's -o follows (docs/files.md).

- An output that is the same file as an input (same device and inode: through symlinks and
  hard links too) is refused, as are two outputs naming one file. Only regular files count:
  `-o /dev/stdout` beside an input read from `/dev/stdin` on the same terminal is fine.
- A symlink at -o is followed: its target is replaced (atomically) and the link stays.
- A character device or FIFO (/dev/null, a terminal, a named pipe) and a descriptor name
  (/dev/stdout, /dev/fd/N, even when it points at a regular file) are written through: the
  finished output is copied into it, nothing is renamed over it.
- A directory, a block device or a socket at -o is refused.
- A replaced regular file keeps its permission bits (and its owner, where the user may set it).

`resolve_output` says what a path at -o is; `check_outputs` is the one same-file check, called
by the command line for every command's declared inputs and outputs (glovesim.cli.Command) and
by library functions whose inputs are only known inside them (a scenario's files).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from glovesim.errors import OutputError

__all__ = ["OutputTarget", "check_outputs", "descriptor_of", "os_error_text", "resolve_output"]


@dataclass(frozen=True)
class OutputTarget:
    """What writing to an -o path means.

    path: the file to write (a symlink's final target). kind: "new" (nothing there yet),
    "file" (a regular file, replaced atomically) or "special" (a character device or FIFO,
    written through). mode, uid, gid: of the regular file replaced (None otherwise)."""

    path: Path
    kind: str
    mode: int | None = None
    uid: int | None = None
    gid: int | None = None


# Names of a process's open file descriptors: written through whatever they point at.
_DESCRIPTOR_PATHS = ("/dev/stdout", "/dev/stderr", "/dev/fd/", "/proc/self/fd/")
_NAMED_DESCRIPTORS = {"/dev/stdout": 1, "/dev/stderr": 2}


def descriptor_of(path: str | Path) -> int | None:
    """The open file descriptor a name like /dev/stdout or /dev/fd/3 stands for, else None.

    Writing goes to that descriptor itself, not to a fresh open() of the name: a new open of
    /dev/stdout redirected to a file would start at offset 0 and truncate it under the shell."""
    text = str(path)
    if text in _NAMED_DESCRIPTORS:
        return _NAMED_DESCRIPTORS[text]
    for prefix in ("/dev/fd/", "/proc/self/fd/"):
        if text.startswith(prefix) and text[len(prefix) :].isdigit():
            return int(text[len(prefix) :])
    return None


def os_error_text(error: OSError) -> str:
    """The operating system's reason, without Python's '[Errno N]' wrapping."""
    return error.strerror or str(error)


def resolve_output(path: str | Path) -> OutputTarget:
    """What an -o path is (following symlinks); OutputError for what must not be written."""
    given = Path(path)
    if str(path) == "":
        raise OutputError("an output path must not be empty")
    try:
        real = Path(os.path.realpath(given))
        info = os.stat(given)  # follows symlinks, including /dev/stdout's to a pipe
    except FileNotFoundError:
        return OutputTarget(real, "new")  # a dangling symlink creates its target
    except (OSError, ValueError) as error:
        text = os_error_text(error) if isinstance(error, OSError) else str(error)
        raise OutputError(f"{given}: cannot use as an output: {text}") from None
    mode = info.st_mode
    if str(given).startswith(_DESCRIPTOR_PATHS) and not stat.S_ISDIR(mode):
        # An open descriptor (`-o /dev/stdout > file`): write into it, keeping the shell's file.
        return OutputTarget(given, "special")
    if stat.S_ISREG(mode):
        return OutputTarget(real, "file", stat.S_IMODE(mode), info.st_uid, info.st_gid)
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        # Opened by the name given: /dev/stdout's target (pipe:[N]) has no usable path.
        return OutputTarget(given, "special")
    if stat.S_ISDIR(mode):
        raise OutputError(f"{given}: is a directory; name a file to write")
    kind = "block device" if stat.S_ISBLK(mode) else "socket" if stat.S_ISSOCK(mode) else "file"
    raise OutputError(f"{given}: is a {kind}; glovesim does not write to one")


def _identity(path: str | Path) -> tuple[int, int] | None:
    """(device, inode) of an existing regular file (symlinks followed), else None."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return (info.st_dev, info.st_ino) if stat.S_ISREG(info.st_mode) else None


def _names(paths: Iterable[str | Path | None]) -> list[str]:
    return [str(p) for p in paths if p is not None and str(p) != ""]


def check_outputs(
    outputs: Iterable[str | Path | None], inputs: Iterable[str | Path | None] = ()
) -> None:
    """Refuse (OutputError) an output that is the same file as an input or as another output.

    None entries (an option not given) are skipped; paths that do not exist cannot clash with
    an input, but two outputs naming the same new file still do."""
    output_names = _names(outputs)
    input_ids: dict[tuple[int, int], str] = {}
    for name in _names(inputs):
        identity = _identity(name)
        if identity is not None:
            input_ids.setdefault(identity, name)
    seen: dict[object, str] = {}
    for name in output_names:
        identity = _identity(name)
        if identity is not None and identity in input_ids:
            source = input_ids[identity]
            same = "" if os.path.abspath(source) == os.path.abspath(name) else f" ({source})"
            raise OutputError(
                f"{name}: is also an input{same}; writing it would destroy the input: "
                "choose another output name"
            )
        if identity is None and os.path.exists(name):
            continue  # a device or FIFO: written through, several writers do not clash
        key: object = identity if identity is not None else os.path.realpath(name)
        if key in seen:
            raise OutputError(f"{name}: names the same file as the output {seen[key]}")
        seen[key] = name
