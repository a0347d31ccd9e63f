"""One variable of a MATLAB .mat file, bounded and with errors that name file and variable.

Files up to MATLAB v7.2 are read with scipy.io.loadmat (no code is executed: MAT files hold
arrays, cell arrays and structs only); v7.3 files are HDF5 and need h5py, which is optional.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from glovesim.errors import DataFormatError

__all__ = ["MAX_MAT_BYTES", "load_variable", "variable_names"]

MAX_MAT_BYTES = 2 * 1024**3  # the published West & Hogan angle file is about 60 MB


def _check_file(path: Path) -> None:
    try:
        size = os.stat(path).st_size
    except FileNotFoundError:
        raise DataFormatError(path, "no such file") from None
    except OSError as error:
        raise DataFormatError(path, f"cannot read: {error.strerror or error}") from None
    if path.is_dir():
        raise DataFormatError(path, "is a directory, not a .mat file")
    if size > MAX_MAT_BYTES:
        raise DataFormatError(path, f"file is {size:,} bytes; the limit is {MAX_MAT_BYTES:,}")


def variable_names(path: str | Path) -> list[str]:
    """The variables a .mat file holds (without loading them)."""
    import scipy.io

    path = Path(path)
    _check_file(path)
    try:
        return [name for name, _, _ in scipy.io.whosmat(path)]
    except NotImplementedError:
        return list(_h5(path).keys())
    except (ValueError, TypeError, OSError) as error:
        raise DataFormatError(path, f"not a readable .mat file ({error})") from None


def load_variable(path: str | Path, name: str) -> np.ndarray:
    """The array (or cell array, as an object array) stored under `name`."""
    import scipy.io

    path = Path(path)
    _check_file(path)
    try:
        contents = scipy.io.loadmat(path, variable_names=[name])
    except NotImplementedError:  # a v7.3 file: HDF5
        return _load_h5(path, name)
    except (ValueError, TypeError, OSError, KeyError) as error:
        raise DataFormatError(path, f"not a readable .mat file ({error})") from None
    if name not in contents:
        names = ", ".join(n for n in variable_names(path)) or "none"
        raise DataFormatError(path, f"no variable '{name}' (the file holds: {names})")
    return contents[name]


def _h5(path: Path):  # -> h5py.File
    try:
        import h5py
    except ImportError:
        raise DataFormatError(
            path, "a MATLAB v7.3 (HDF5) file: install h5py to read it, or save it with -v7"
        ) from None
    try:
        return h5py.File(path, "r")
    except OSError as error:
        raise DataFormatError(path, f"not a readable .mat file ({error})") from None


def _load_h5(path: Path, name: str) -> np.ndarray:
    """A numeric array or a cell array of numeric arrays from a v7.3 file (MATLAB stores them
    transposed: column-major)."""
    with _h5(path) as handle:
        if name not in handle:
            raise DataFormatError(
                path, f"no variable '{name}' (the file holds: {', '.join(handle.keys())})"
            )
        item = handle[name]
        if item.dtype.kind == "O":  # a cell array: references to the cells' datasets
            refs = item[()].T
            out = np.empty(refs.shape, dtype=object)
            for index in np.ndindex(refs.shape):
                out[index] = np.asarray(handle[refs[index]][()]).T
            return out
        return np.asarray(item[()]).T
