"""CSV columns: the fast (pyarrow) and precise (cell by cell) paths agree, blocks, limits."""

from __future__ import annotations

import numpy as np
import pytest

from glovesim import table_io
from glovesim.errors import DataFormatError
from glovesim.table_io import read_csv_columns, read_csv_header, write_csv_blocks


def test_fast_and_precise_paths_agree(tmp_path, monkeypatch):
    rng = np.random.default_rng(0)
    n = 30_000  # several blocks
    monkeypatch.setattr(table_io, "_BLOCK_BYTES", 1 << 16)
    values = rng.normal(0, 50, (n, 3))
    values[rng.random((n, 3)) < 0.01] = np.nan
    labels = np.array([f"trial {k // 1000}" for k in range(n)], dtype=object)
    path = tmp_path / "x.csv"
    write_csv_blocks(path, ["name", "a", "b", "c"], [[labels, *values.T]])
    header = read_csv_header(str(path), max_bytes=1 << 30)
    fast = read_csv_columns(str(path), header, numeric={"a", "b", "c"}, required=set(), max_rows=n)
    precise = table_io._read_precise(str(path), header, header, {"a", "b", "c"}, set(), n)
    for name in "abc":
        np.testing.assert_array_equal(fast[name], precise[name])
        np.testing.assert_array_equal(fast[name], values[:, "abc".index(name)])
    assert fast["name"].tolist() == precise["name"].tolist() == labels.tolist()


def test_rows_past_the_limit_and_a_bad_cell_in_a_late_block(tmp_path, monkeypatch):
    monkeypatch.setattr(table_io, "_BLOCK_BYTES", 1 << 12)
    lines = ["t"] + [str(k) for k in range(5000)]
    lines[4321] = "oops"
    path = tmp_path / "t.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataFormatError, match="not a number: 'oops'") as info:
        read_csv_columns(str(path), ["t"], numeric={"t"}, required={"t"}, max_rows=10_000)
    assert (info.value.row, info.value.column) == (4322, "t")
    with pytest.raises(DataFormatError, match="more than 100 data rows"):
        read_csv_columns(str(path), ["t"], numeric={"t"}, required={"t"}, max_rows=100)


def test_blocks_write_decimals_and_empty_cells(tmp_path):
    path = tmp_path / "o.csv"
    blocks = [[np.array(["x"]), np.array([1 / 3])], [np.array(["y"]), np.array([np.nan])]]
    write_csv_blocks(path, ["k", "v"], blocks, decimals=[None, 4])
    assert path.read_text() == "k,v\nx,0.3333\ny,\n"


def test_header_errors(tmp_path):
    with pytest.raises(DataFormatError, match="no such file"):
        read_csv_header(str(tmp_path / "none.csv"), max_bytes=10)
    with pytest.raises(DataFormatError, match="is a directory"):
        read_csv_header(str(tmp_path), max_bytes=10)
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00a,b\n")
    with pytest.raises(DataFormatError, match="not a readable CSV"):
        read_csv_header(str(tmp_path / "bin.csv"), max_bytes=100)


def test_a_header_with_a_quoted_line_break(tmp_path):
    path = tmp_path / "h.csv"
    path.write_text('"a\nb",c\n1,2\n')
    header = read_csv_header(str(path), max_bytes=100)
    assert header == ["a\nb", "c"]
    columns = read_csv_columns(str(path), header, numeric={"c"}, required={"c"}, max_rows=10)
    assert columns["c"].tolist() == [2.0] and columns["a\nb"].tolist() == ["1"]


def test_every_double_round_trips_exactly(tmp_path):
    rng = np.random.default_rng(1)
    values = rng.normal(size=5000) * 10.0 ** rng.uniform(-300, 300, 5000)
    values[:6] = [0.0, -0.0, 5e-324, 1.7976931348623157e308, 0.1 + 0.2, 1 / 3]
    path = tmp_path / "d.csv"
    write_csv_blocks(path, ["v"], [[values]])
    again = read_csv_columns(str(path), ["v"], numeric={"v"}, required={"v"}, max_rows=10**4)
    assert again["v"].tobytes() == values.tobytes()  # bit for bit, the sign of zero too
