"""One variable of a .mat file: found, or an error naming file and variable."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from glovesim.errors import DataFormatError
from glovesim.importers.matfile import load_variable, variable_names


def test_load_variable_and_errors(tmp_path):
    path = tmp_path / "g.mat"
    scipy.io.savemat(path, {"angles": np.arange(6.0).reshape(3, 2)})
    np.testing.assert_array_equal(load_variable(path, "angles"), np.arange(6.0).reshape(3, 2))
    assert variable_names(path) == ["angles"]
    with pytest.raises(DataFormatError, match="no variable 'x' \\(the file holds: angles\\)"):
        load_variable(path, "x")
    (tmp_path / "fake.mat").write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(DataFormatError, match="fake.mat: not a readable .mat file"):
        load_variable(tmp_path / "fake.mat", "x")
    with pytest.raises(DataFormatError, match="no such file"):
        load_variable(tmp_path / "none.mat", "x")
