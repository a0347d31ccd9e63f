"""What a scenario file may read: files under its own folder and the packaged assets.

A scenario names files: an object's MJCF ([object].name), a recording ([source].file), a
calibration ([estimator].calibration); an object's MJCF names more (<include file=...>, meshes,
textures, the compiler's meshdir/texturedir/assetdir). A scenario someone else wrote should not
be able to make `glovesim run` read /etc/passwd or ~/.ssh, so each of these paths, with its
symlinks resolved, must lie under the scenario's folder or under the packaged mjcf/ and
scenarios/ (glovesim.paths). `allow_outside=True` (`glovesim run --allow-outside`) lifts the
rule for scenarios the user trusts.

The MJCF of an object is checked before MuJoCo opens it, by reading the XML with the standard
library: every include is followed (bounded in depth and count), and every asset file is checked
against each folder MuJoCo might resolve it from (the model's folder, the including file's
folder, meshdir, texturedir, assetdir), so no reading of MuJoCo's lookup order can escape.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from collections.abc import Sequence
from pathlib import Path

from glovesim.errors import ScenarioError
from glovesim.paths import MJCF_DIR, SCENARIOS_DIR

__all__ = ["MAX_INCLUDES", "MAX_MJCF_BYTES", "allowed_roots", "check_mjcf", "confine"]

# Bounds on what the check reads: a model with more includes than this, or nested deeper, or
# an XML file larger than this, is refused rather than followed.
MAX_INCLUDES = 64
_MAX_DEPTH = 8
MAX_MJCF_BYTES = 64 * 1024 * 1024

_DIR_ATTRIBUTES = ("meshdir", "texturedir", "assetdir")


def allowed_roots(folder: Path) -> tuple[Path, ...]:
    """The folders a scenario in `folder` may read from: its own and the packaged assets."""
    return tuple(dict.fromkeys(p.resolve() for p in (folder, MJCF_DIR, SCENARIOS_DIR)))


def _inside(path: Path, roots: Sequence[Path]) -> bool:
    resolved = path.resolve()
    return any(resolved.is_relative_to(root) for root in roots)


def _outside_error(where: str, field: str, value: str, path: Path, roots: Sequence[Path]) -> str:
    return (
        f"{where}: {field}: '{value}' resolves to {path.resolve()}, outside the scenario's "
        f"folder {roots[0]} and the packaged assets (--allow-outside permits it)"
    )


def confine(
    path: Path,
    roots: Sequence[Path],
    where: str,
    field: str,
    *,
    written: str | None = None,
    allow_outside: bool = False,
) -> Path:
    """`path` itself, once its resolved form (symlinks followed) is under one of `roots`.
    `written`: the value as the scenario wrote it, for the error (default: `path`)."""
    if not allow_outside and not _inside(path, roots):
        raise ScenarioError(_outside_error(where, field, written or str(path), path, roots))
    return path


def _read_xml(path: Path, where: str, field: str) -> ElementTree.Element:
    try:
        size = path.stat().st_size
        if size > MAX_MJCF_BYTES:
            raise ScenarioError(
                f"{where}: {field}: {path} is {size} bytes, more than {MAX_MJCF_BYTES} for MJCF"
            )
        return ElementTree.fromstring(path.read_bytes())
    except ElementTree.ParseError as error:
        raise ScenarioError(f"{where}: {field}: {path}: not valid XML ({error})") from None
    except OSError as error:
        raise ScenarioError(f"{where}: {field}: {path}: cannot read ({error.strerror})") from None


def check_mjcf(
    path: Path, roots: Sequence[Path], where: str, field: str, *, allow_outside: bool = False
) -> None:
    """Refuse an MJCF file whose includes or asset files reach outside `roots` (see the module
    docstring). The file itself must already be confined."""
    if allow_outside:
        return
    documents = _documents(path, roots, where, field)
    model_dir = path.parent
    # Every folder a relative file= could be resolved from; a compiler setting in any of the
    # files applies to all of them.
    bases = {model_dir, *(file.parent for file, _ in documents)}
    for file, root in documents:
        for element in root.iter("compiler"):
            for name in _DIR_ATTRIBUTES:
                value = element.get(name)
                if value:
                    folder = model_dir / value
                    if not _inside(folder, roots):
                        label = f"{field}: {file.name} <compiler {name}>"
                        raise ScenarioError(_outside_error(where, label, value, folder, roots))
                    bases.add(folder)
    for file, root in documents:
        for element in root.iter():
            for name, value in element.attrib.items():
                if not name.startswith("file") or not value:
                    continue
                for base in bases:
                    if not _inside(base / value, roots):
                        label = f"{field}: {file.name} <{element.tag} {name}>"
                        raise ScenarioError(
                            _outside_error(where, label, value, base / value, roots)
                        )


def _documents(
    path: Path, roots: Sequence[Path], where: str, field: str
) -> list[tuple[Path, ElementTree.Element]]:
    """The model file and every file it includes, transitively, each parsed once."""
    documents: list[tuple[Path, ElementTree.Element]] = []
    pending: list[tuple[Path, int]] = [(path, 0)]
    seen: set[Path] = set()
    while pending:
        current, depth = pending.pop()
        if current.resolve() in seen:
            continue
        seen.add(current.resolve())
        if len(seen) > MAX_INCLUDES or depth > _MAX_DEPTH:
            raise ScenarioError(
                f"{where}: {field}: {path} includes more than {MAX_INCLUDES} files or nests "
                f"them deeper than {_MAX_DEPTH}"
            )
        root = _read_xml(current, where, field)
        documents.append((current, root))
        for element in root.iter("include"):
            value = element.get("file")
            if not value:
                continue
            # Followed from both folders an include could be read from (the top model's and the
            # including file's); an include outside is refused before it is read.
            for candidate in dict.fromkeys((path.parent / value, current.parent / value)):
                if not _inside(candidate, roots):
                    label = f"{field}: {current.name} <include file>"
                    raise ScenarioError(_outside_error(where, label, value, candidate, roots))
                if candidate.is_file():
                    pending.append((candidate, depth + 1))
    return documents
