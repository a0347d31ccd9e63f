"""A CSV file as named columns: read fast, and still say exactly where a bad cell is.

Reading takes two paths. The fast one is pyarrow's CSV reader (C++, block-parallel, typed
columns, about the data's own size in memory). When it refuses a file (a malformed number, a
row with the wrong number of cells, a quoted newline, bad UTF-8), the precise path reads the
file again cell by cell with the csv module and raises the DataFormatError that names the row
and column; files that only the precise path accepts (a number with surrounding spaces) read
there too. Both paths return the same columns: numbers as float64 with NaN for an empty cell,
text as object arrays.

Writing goes through pyarrow as well: floats as the shortest text that reads back to the same
double (callers round first for a fixed precision), NaN as an empty cell, text unquoted unless
a value needs quotes.
"""

from __future__ import annotations

import csv
import math
import os
from array import array
from collections.abc import Collection, Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from glovesim.atomic import atomic_write
from glovesim.errors import DataFormatError

__all__ = ["read_csv_columns", "read_csv_header", "write_csv_blocks"]

# Blocks of this many bytes are parsed at a time: bounds the memory above the result.
_BLOCK_BYTES = 1 << 21
_WRITE_ROWS = 1 << 13  # rows formatted at a time when writing
_STRUCTURAL = (",", '"', "\n", "\r")


def read_csv_header(path: str, *, max_bytes: int) -> list[str]:
    """The header row, cells stripped; errors for a missing, unreadable, empty or huge file."""
    try:
        size = os.stat(path).st_size
        with open(path, encoding="utf-8-sig", newline="") as handle:
            header = next(csv.reader(handle), None)
    except FileNotFoundError:
        raise DataFormatError(path, "no such file") from None
    except IsADirectoryError:
        raise DataFormatError(path, "is a directory, not a CSV file") from None
    except (csv.Error, UnicodeDecodeError) as error:
        raise DataFormatError(path, f"not a readable CSV file ({error})") from None
    except OSError as error:
        raise DataFormatError(path, f"cannot read: {error.strerror or error}") from None
    if size > max_bytes:
        raise DataFormatError(
            path, f"file is {size:,} bytes; the limit is {max_bytes:,} (split the recording)"
        )
    if header is None or not any(cell.strip() for cell in header):
        raise DataFormatError(path, "empty file: no header row")
    return [cell.strip() for cell in header]


def read_csv_columns(
    path: str,
    header: Sequence[str],
    *,
    numeric: Collection[str],
    required: Collection[str],
    max_rows: int,
    include: Collection[str] | None = None,
    strip: Collection[str] = (),
) -> dict[str, np.ndarray]:
    """The columns of the file's body, by header name (all, or those in `include`).

    `numeric` columns parse as float64; a cell there must be a finite number, or empty (NaN)
    unless the column is also `required`. Other columns are text, with surrounding spaces
    removed in the `strip` columns; equal texts are one object. A DataFormatError names the
    row (the header is row 1) and column of the first bad cell, or the first row past
    `max_rows` data rows."""
    wanted = [name for name in header if include is None or name in include]
    columns = _read_fast(path, header, wanted, numeric, max_rows, strip)
    if columns is None:
        return _read_precise(path, header, wanted, numeric, required, max_rows, strip)
    for name in wanted:
        if name not in numeric:
            continue
        values, empty = columns[name]
        bad = np.isinf(values) | (np.isnan(values) & ~empty)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise DataFormatError(
                path, f"not a finite number: {values[k]!r}", row=k + 2, column=name
            )
        if name in required and empty.any():
            k = int(np.flatnonzero(empty)[0])
            raise DataFormatError(path, "empty cell (a missing value)", row=k + 2, column=name)
        columns[name] = values
    return columns


class _Growing:
    """A float64 column filled batch by batch, sized from the first batch's bytes per row."""

    def __init__(self, capacity: int) -> None:
        self.values = np.empty(capacity)
        self.empty = np.zeros(capacity, dtype=bool)
        self.size = 0

    def append(self, values: np.ndarray, empty: np.ndarray | None) -> None:
        stop = self.size + len(values)
        if stop > len(self.values):
            capacity = max(stop, int(len(self.values) * 1.5))
            self.values = np.resize(self.values, capacity)
            self.empty = np.resize(self.empty, capacity)
        self.values[self.size : stop] = values
        self.empty[self.size : stop] = False if empty is None else empty
        self.size = stop

    def result(self) -> tuple[np.ndarray, np.ndarray]:
        return self.values[: self.size], self.empty[: self.size]


def _read_fast(
    path: str,
    header: Sequence[str],
    wanted: Sequence[str],
    numeric: Collection[str],
    max_rows: int,
    strip: Collection[str] = (),
) -> dict | None:
    """pyarrow's reader: (values, empty mask) per numeric column, text per other; None when it
    refuses the file (the precise path then says why, or reads it).

    Batches are copied into numpy as they arrive, so arrow holds a few blocks at a time and
    the numbers exist once, in their final arrays."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    text_type = pa.dictionary(pa.int32(), pa.string())
    types = {name: pa.float64() if name in numeric else text_type for name in wanted}
    read_options = pacsv.ReadOptions(column_names=list(header), use_threads=False)
    # One record per line, so that record k is line k + 2 in every message.
    parse_options = pacsv.ParseOptions(newlines_in_values=False, ignore_empty_lines=False)
    convert_options = pacsv.ConvertOptions(
        column_types=types,
        include_columns=list(wanted),
        null_values=[""],
        strings_can_be_null=False,
        quoted_strings_can_be_null=False,
    )
    size = max(os.stat(path).st_size, 1)
    numbers: dict[str, _Growing] = {}
    texts: dict[str, list[np.ndarray]] = {name: [] for name in wanted if name not in numeric}
    rows = 0
    try:
        for piece in _line_blocks(path):
            if piece is None:
                return None
            table = pacsv.read_csv(
                pa.py_buffer(piece),
                read_options=read_options,
                parse_options=parse_options,
                convert_options=convert_options,
                memory_pool=_memory_pool(),
            )
            rows += table.num_rows
            if rows > max_rows:
                raise DataFormatError(
                    path,
                    f"more than {max_rows:,} data rows (split the recording)",
                    row=max_rows + 2,
                )
            if not numbers:
                guess = int(table.num_rows * size / len(piece) * 1.05) + 16
                numbers = {
                    name: _Growing(min(guess, max_rows)) for name in wanted if name in numeric
                }
            for name in wanted:
                for chunk in table.column(name).chunks:
                    if name in numeric:
                        empty = (
                            chunk.is_null().to_numpy(zero_copy_only=False)
                            if chunk.null_count
                            else None
                        )
                        numbers[name].append(chunk.to_numpy(zero_copy_only=False), empty)
                    else:
                        words = chunk.dictionary.to_pylist()
                        if name in strip:
                            words = [w.strip() for w in words]
                        words = np.array(words, dtype=object)
                        texts[name].append(words[chunk.indices.to_numpy()])
            del table
    except pa.ArrowException:
        return None
    if rows == 0:
        return None  # the precise path explains an empty body
    columns: dict = {}
    for name in wanted:
        if name in numeric:
            columns[name] = numbers[name].result()
        else:
            columns[name] = np.concatenate(texts[name])
    return columns


def _line_blocks(path: str) -> Iterator[bytes | memoryview | None]:
    """The body of the file in blocks of whole lines (about _BLOCK_BYTES each); None when the
    header spans lines or a line is longer than a block (the precise path deals with those)."""
    with open(path, "rb") as handle:
        if handle.readline().count(b'"') % 2:  # the header goes on past a quoted line break
            yield None
            return
        carry = b""
        while True:
            block = handle.read(_BLOCK_BYTES)
            if not block:
                break
            data = carry + block
            cut = data.rfind(b"\n") + 1
            if cut == 0:
                if len(data) > _BLOCK_BYTES:
                    yield None
                    return
                carry = data
                continue
            carry = data[cut:]
            if _has_blank_line(data, cut):
                yield None  # arrow would read a blank line as a row of empty cells
                return
            yield memoryview(data)[:cut]
        if carry.strip():
            yield carry


def _has_blank_line(data: bytes, cut: int) -> bool:
    """Whether the whole lines data[:cut] include an empty one (a block starts at the start of
    a line, so a leading newline is one). Lines of spaces need no check: arrow counts one cell
    there and refuses the row."""
    return (
        data.startswith((b"\n", b"\r\n"))
        or data.find(b"\n\n", 0, cut) >= 0
        or data.find(b"\n\r\n", 0, cut) >= 0
    )


def _memory_pool():  # -> pyarrow.MemoryPool
    """The C library's malloc: it gives freed blocks back, where arrow's own pool keeps them
    (its default pool held on to half the file's size again after a read)."""
    import pyarrow as pa

    return pa.system_memory_pool()


def _records(path: str) -> Iterator[list[str]]:
    try:
        with open(path, encoding="utf-8-sig", newline="") as handle:
            reader = csv.reader(handle)
            next(reader, None)
            yield from reader
    except (csv.Error, UnicodeDecodeError) as error:
        raise DataFormatError(path, f"not a readable CSV file ({error})") from None
    except OSError as error:
        raise DataFormatError(path, f"cannot read: {error.strerror or error}") from None


def _parse_float(text: str, path: str, row: int, column: str, *, required: bool) -> float:
    text = text.strip()
    if not text:
        if required:
            raise DataFormatError(path, "empty cell (a missing value)", row=row, column=column)
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise DataFormatError(path, f"not a number: {text!r}", row=row, column=column) from None
    if not math.isfinite(value):
        raise DataFormatError(path, f"not a finite number: {text!r}", row=row, column=column)
    return value


def _read_precise(
    path: str,
    header: Sequence[str],
    wanted: Sequence[str],
    numeric: Collection[str],
    required: Collection[str],
    max_rows: int,
    strip: Collection[str] = (),
) -> dict[str, np.ndarray]:
    """Cell by cell, streaming: the first bad cell raises with its row and column. Numbers
    are kept as packed doubles and equal texts as one object, so memory stays near the data's
    own size here too."""
    width = len(header)
    chosen = [(i, name) for i, name in enumerate(header) if name in wanted]
    numbers: dict[int, array] = {i: array("d") for i, name in chosen if name in numeric}
    texts: dict[int, list[str]] = {i: [] for i, name in chosen if name not in numeric}
    seen: dict[str, str] = {}
    need = {i for i, name in enumerate(header) if name in required}
    blank_since: int | None = None  # blank lines are allowed only at the end
    rows = 0
    for k, cells in enumerate(_records(path)):
        row = k + 2
        if not any(cell.strip() for cell in cells):
            blank_since = row if blank_since is None else blank_since
            continue
        if blank_since is not None:
            raise DataFormatError(path, "blank line inside the data", row=blank_since)
        if len(cells) != width:
            raise DataFormatError(
                path, f"has {len(cells)} cells, the header has {width} columns", row=row
            )
        rows += 1
        if rows > max_rows:
            raise DataFormatError(
                path, f"more than {max_rows:,} data rows (split the recording)", row=row
            )
        for i, values in numbers.items():
            values.append(_parse_float(cells[i], path, row, header[i], required=i in need))
        for i, words in texts.items():
            word = cells[i].strip() if header[i] in strip else cells[i]
            words.append(seen.setdefault(word, word))
    if rows == 0:
        raise DataFormatError(path, "no data rows after the header")
    columns: dict[str, np.ndarray] = {}
    for i, name in chosen:
        if i in numbers:
            columns[name] = np.frombuffer(numbers.pop(i), dtype=float).copy()
        else:
            columns[name] = np.array(texts.pop(i), dtype=object)
    return columns


def write_csv_blocks(
    path: str | Path,
    header: Sequence[str],
    blocks: Iterable[Sequence[np.ndarray]],
    *,
    decimals: Sequence[int | None] | None = None,
) -> None:
    """Write columns as CSV, atomically: `blocks` yields the columns of successive row ranges
    (one block: the whole file), formatted _WRITE_ROWS rows at a time, so memory holds a
    block, never the file's text.

    Float arrays: the shortest text that reads back to the same double, after rounding to
    `decimals[i]` places where that is given; NaN is an empty cell. Any other array is text
    (str() of each value), quoted only where a value needs it."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    places = list(decimals) if decimals is not None else [None] * len(header)
    pool = _memory_pool()
    names = [f"c{i}" for i in range(len(header))]

    def tables() -> Iterator[tuple]:  # (pyarrow table, write options) per _WRITE_ROWS rows
        for series in blocks:
            if len(series) != len(header):
                raise ValueError(f"{len(series)} columns for a header of {len(header)}")
            rows = len(series[0]) if len(series) else 0
            for start in range(0, rows, _WRITE_ROWS):
                arrays = []
                needs_quotes = False
                for values, place in zip(series, places, strict=True):
                    part = np.asarray(values[start : start + _WRITE_ROWS])
                    if part.dtype.kind == "f":
                        if place is not None:
                            # + 0.0 turns the -0.0 of a tiny negative value into 0.0.
                            part = np.round(part, place) + 0.0
                        arrays.append(
                            pa.array(part, type=pa.float64(), from_pandas=True, memory_pool=pool)
                        )
                        continue
                    words = part.astype(str)
                    # Labels repeat on every row: look at each distinct one once.
                    distinct = set(words.tolist())
                    needs_quotes |= any(any(m in w for m in _STRUCTURAL) for w in distinct)
                    arrays.append(pa.array(words, type=pa.string(), memory_pool=pool))
                options = pacsv.WriteOptions(
                    include_header=False, quoting_style="needed" if needs_quotes else "none"
                )
                yield pa.Table.from_arrays(arrays, names=names), options

    with atomic_write(path, "w", newline="") as text_handle:
        csv.writer(text_handle, lineterminator="\n").writerow(header)
        text_handle.flush()
        for table, options in tables():
            pacsv.write_csv(table, text_handle.buffer, write_options=options)
