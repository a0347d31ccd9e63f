"""The generic importer: a TOML map of source columns to canonical joints, .csv and .mat."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from glovesim.cli import main
from glovesim.data import read_recording
from glovesim.errors import DataFormatError
from glovesim.importers.generic import import_generic, load_column_map

MAP = """
[source]
time = "time_ms"
time_scale = 0.001
trial = "take"
pattern_name = "power"

[joints.index_pip]
column = "IndexPIP"
units = "rad"
scale = -1.0

[joints]
thumb_mcp = { column = "ThumbMCP", offset = 5.0 }
"""


def write(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_csv_import(tmp_path, capsys):
    columns = write(tmp_path, "map.toml", MAP)
    source = write(
        tmp_path,
        "glove.csv",
        "take,time_ms,IndexPIP,ThumbMCP,Ignored\n"
        "A,1000,-0.5,10,x\nA,1010,-0.6,12,y\nB,2000,-0.1,3,z\n",
    )
    out = tmp_path / "out.csv"
    assert main(["import", "csv", str(source), "--columns", str(columns), "-o", str(out)]) == 0
    assert "2 trial(s), 3 rows" in capsys.readouterr().out
    recording = read_recording(out, require_angles=True)
    np.testing.assert_allclose(recording.angles["index_pip"], np.degrees([0.5, 0.6, 0.1]))
    np.testing.assert_allclose(recording.angles["thumb_mcp"], [15, 17, 8])
    np.testing.assert_allclose(recording.t, [0, 0.01, 0])  # since each trial's start
    assert recording.patterns() == ["power"]
    assert [t.name for t in recording.trials()] == ["A", "B"]


def test_mat_import_by_column_number_and_rate(tmp_path):
    data = np.column_stack([np.linspace(0, 1, 50), np.linspace(0, 90, 50)])
    scipy.io.savemat(tmp_path / "g.mat", {"data": data, "thumb": np.full((50, 1), 4.0)})
    columns = write(
        tmp_path,
        "m.toml",
        '[source]\nvariable = "data"\nrate_hz = 50\npattern_name = "tip"\n'
        '[joints]\nindex_pip = 2\nthumb_ip = "thumb"\n'
        '[joints.index_mcp]\ncolumn = 1\nunits = "rad"\n',
    )
    summary = import_generic("mat", tmp_path / "g.mat", columns, tmp_path / "o.csv")
    assert summary.rows == 50 and summary.trials == 1
    recording = read_recording(tmp_path / "o.csv")
    np.testing.assert_allclose(recording.angles["index_pip"], data[:, 1])
    np.testing.assert_allclose(recording.angles["index_mcp"], np.degrees(data[:, 0]))
    np.testing.assert_allclose(recording.t[-1], 49 / 50)
    assert recording.trial[0] == "g"


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[joints.index_pipp]\ncolumn = 'a'\n", "not a canonical joint"),
        ("[joints.index_pip]\ncolumn = 'a'\nunits = 'grad'\n", "units must be 'deg' or 'rad'"),
        ("[joints.index_pip]\ncolumn = 'a'\ncolour = 1\n", "unknown key(s) colour"),
        ("[joints.index_pip]\ncolumn = 'a'\nscale = nan\n", "scale must be a finite number"),
        ("[joints.index_pip]\ncolumn = 0\n", "count from 1"),
        ("[source]\nrate_hz = 1e12\n[joints]\nindex_pip = 'a'\n", "at most"),
        ("[source]\nspeed = 1\n[joints]\nindex_pip = 'a'\n", "unknown key(s) in [source]"),
        ("[source]\n", "no [joints.<name>] tables"),
        ("[joints\n", "not valid TOML"),
    ],
)
def test_bad_maps_name_file_and_key(tmp_path, text, fragment):
    path = write(tmp_path, "bad.toml", text)
    with pytest.raises(DataFormatError) as info:
        load_column_map(path)
    assert fragment in str(info.value) and str(path) in str(info.value)


def test_bad_sources_name_file_row_and_column(tmp_path, capsys):
    columns = write(tmp_path, "map.toml", MAP)
    cases = [
        ("take,time_ms,IndexPIP\nA,0,1\n", "no column 'ThumbMCP'"),
        ("take,time_ms,IndexPIP,ThumbMCP\nA,0,-0.5,10\nA,10,x,12\n", "row 3, column 'IndexPIP'"),
        ("take,time_ms,IndexPIP,ThumbMCP\nA,0,-0.5,1e308\n", "row 2, column 'thumb_mcp'"),
        ("take,time_ms,IndexPIP,ThumbMCP\nA,0,-0.5,1\nA,-10,-0.5,1\n", "time goes backwards"),
    ]
    for k, (text, fragment) in enumerate(cases):
        source = write(tmp_path, f"s{k}.csv", text)
        argv = ["import", "csv", str(source), "--columns", str(columns), "-o", str(tmp_path / "o")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert fragment in err and err.count("\n") == 1
    scipy.io.savemat(tmp_path / "g.mat", {"data": np.zeros((3, 2))})
    columns = write(tmp_path, "m.toml", '[source]\nvariable = "data"\n[joints]\nindex_pip = 3\n')
    with pytest.raises(DataFormatError, match="has 2 columns, not 3"):
        import_generic("mat", tmp_path / "g.mat", columns, tmp_path / "o.csv")


def test_the_output_may_not_be_an_input(tmp_path, capsys):
    columns = write(tmp_path, "map.toml", MAP)
    source = write(tmp_path, "g.csv", "take,time_ms,IndexPIP,ThumbMCP\nA,0,-0.5,10\n")
    for output in (source, columns):
        argv = ["import", "csv", str(source), "--columns", str(columns), "-o", str(output)]
        assert main(argv) == 2
        assert "is also an input" in capsys.readouterr().err
    assert source.read_text().startswith("take,")
