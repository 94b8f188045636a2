"""Tables of numbers: ``.csv`` with a header row, whitespace text ``.txt``/``.dat`` without.

Both parse into a :class:`Table` (named columns, the file line of every row) that
:func:`demonstration_from_table` turns into a :class:`~demoskill.demo.Demonstration`; the
JSON manifest reuses the same path. Every problem is reported with the file and line.

CSV: the first non-empty row names the columns; a column named ``t`` or ``time`` holds the
time stamps in seconds, otherwise the rows are ``1 / rate`` seconds apart. Whitespace text: no
header, one row per time step (as ``../shared/data/mocap6``); lines starting with ``#`` are
comments, except ``# channels: a b c`` (column names) and ``# rate: 10`` (Hz), which the writer
uses so that a file it wrote reads back exactly.
"""

from __future__ import annotations

import array
import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import write_text_atomic
from demoskill.demo import Demonstration
from demoskill.io._common import (
    DEFAULT_RATE,
    RowNames,
    build_demonstration,
    check_names,
    check_quaternion_channels,
    check_rate,
    check_times,
    fail,
    parse_number,
    reader_metadata,
    text_lines,
    uniform_times,
)

#: Column names recognised as the time column of a table, in order of preference.
TIME_COLUMNS = ("t", "time")


@dataclass(frozen=True)
class Table:
    """Numbers read from a text file: ``data`` (n_rows, n_columns) and where they came from.

    ``lines`` holds the file line of every row (an int64 array: 8 bytes a row).
    """

    path: Path
    names: tuple[str, ...] | None
    data: np.ndarray
    lines: np.ndarray
    rate: float | None = None

    def where(self) -> RowNames:
        return RowNames(self.lines, "line {}")


class _Rows:
    """Rows of numbers gathered one line at a time: memory is 8 bytes per number kept (and
    per row, its line number), never the text of the file."""

    def __init__(self, path: Path, width: int | None) -> None:
        self.path = path
        self.width = width
        self.values = array.array("d")
        self.lines = array.array("q")

    def add(self, number: int, tokens: list[str]) -> None:
        if self.width is None:
            self.width = len(tokens)
        if len(tokens) != self.width:
            raise fail(
                self.path,
                f"line {number} has {len(tokens)} values; expected {self.width} like the rows "
                "before",
            )
        try:
            self.values.extend(map(float, tokens))
        except ValueError:
            for c, token in enumerate(tokens):  # which token: the message names it
                parse_number(self.path, token, f"line {number}, column {c + 1}")
        self.lines.append(number)

    def table(self, names: tuple[str, ...] | None, rate: float | None = None) -> Table:
        if not self.lines:
            raise fail(self.path, "no data rows")
        data = np.frombuffer(self.values, dtype=float).reshape(len(self.lines), -1)
        finite = np.isfinite(data)
        if not finite.all():
            row = int(np.flatnonzero(~finite.all(axis=1))[0])
            column = int(np.flatnonzero(~finite[row])[0])
            raise fail(
                self.path,
                f"line {self.lines[row]}, column {column + 1}: value {str(data[row, column])!r} is "
                "not finite (NaN or inf)",
            )
        lines = np.frombuffer(self.lines, dtype=np.int64)
        return Table(self.path, names, data, lines, rate)


def read_whitespace_table(path: Path) -> Table:
    """Parse a headerless whitespace-separated text file (``#`` comments, directives), one
    line at a time."""
    names: tuple[str, ...] | None = None
    rate: float | None = None
    rows: _Rows | None = None
    with text_lines(path) as lines:
        for number, line in lines:
            stripped = line.strip()
            if not stripped:
                continue
            if stripped.startswith("#"):
                key, _, value = stripped[1:].partition(":")
                if key.strip() == "channels" and rows is None:
                    names = check_names(path, value.split(), f"line {number}: channels")
                elif key.strip() == "rate" and rows is None:
                    rate = check_rate(path, value.strip())
                continue
            if rows is None:
                rows = _Rows(path, None if names is None else len(names))
            rows.add(number, stripped.split())
    return (rows or _Rows(path, None)).table(names, rate)


def read_csv_table(path: Path) -> Table:
    """Parse a CSV file whose first non-empty row names the columns, one row at a time."""
    names: tuple[str, ...] | None = None
    rows: _Rows | None = None
    with text_lines(path) as lines:
        reader = csv.reader((line for _, line in lines), skipinitialspace=True)
        try:
            for row in reader:
                cells = [cell.strip() for cell in row]
                if not any(cells) or row[0].lstrip().startswith("#"):
                    continue
                if names is None:
                    names = _header(path, cells, reader.line_num)
                    rows = _Rows(path, len(names))
                    continue
                rows.add(reader.line_num, cells)
        except csv.Error as exc:
            raise fail(path, f"line {reader.line_num}: not valid CSV: {exc}") from None
    if names is None or rows is None:
        raise fail(path, "empty file: expected a header row of channel names")
    return rows.table(names)


def _header(path: Path, cells: list[str], line: int) -> tuple[str, ...]:
    names = check_names(path, cells, f"header (line {line})")
    if all(_is_number(name) for name in names):
        raise fail(
            path,
            f"line {line} holds numbers, not channel names; a CSV file needs a header "
            "row (headerless data goes in .txt/.dat)",
        )
    return names


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def demonstration_from_table(
    table: Table,
    *,
    fmt: str,
    rate: float | None = None,
    channels: Sequence[str] | None = None,
    columns: Sequence[str] | None = None,
    joints: Sequence[str] | None = None,
    time_column: str | None = None,
    name: str | None = None,
    scene: Any = None,
    metadata: dict | None = None,
    source: Path | None = None,
) -> Demonstration:
    """Build a demonstration from a parsed table.

    Parameters
    ----------
    rate : float, optional
        Hz between rows when the table has no time column (default: the file's ``# rate``
        directive, else 10 Hz); recorded in ``metadata["rate"]``.
    channels : sequence of str, optional
        The value channels, in order (default: every column but time and joints). For a
        headerless table without ``columns`` they name all columns.
    columns : sequence of str, optional
        Names of every column of a headerless table.
    joints : sequence of str, optional
        Columns holding the joint trajectory.
    time_column : str, optional
        Name of the time column (default ``t`` or ``time`` when present).
    """
    path = table.path
    names = table.names
    width = table.data.shape[1]
    if names is None:
        names = columns if columns is not None else channels
        names = tuple(names) if names is not None else tuple(f"c{j}" for j in range(width))
        names = check_names(path, names, "column names")
        if len(names) != width:
            raise fail(path, f"{len(names)} column names given for {width} columns in the file")
    elif columns is not None:
        raise fail(path, "'columns' applies only to headerless text; the CSV header names them")
    index = {n: j for j, n in enumerate(names)}

    def pick(wanted: Sequence[str], what: str) -> list[int]:
        wanted = check_names(path, wanted, what)
        missing = [w for w in wanted if w not in index]
        if missing:
            raise fail(path, f"{what}: no column {missing[0]!r} (columns: {' '.join(names)})")
        return [index[w] for w in wanted]

    if time_column is None:
        time_column = next((c for c in TIME_COLUMNS if c in index), None)
    elif time_column not in index:
        raise fail(path, f"no time column {time_column!r} (columns: {' '.join(names)})")
    joint_cols = pick(joints, "joints") if joints else []
    taken = {*joint_cols, *([index[time_column]] if time_column else [])}
    if channels is not None and (table.names is not None or columns is not None):
        value_cols = pick(channels, "channels")
    else:
        value_cols = [j for j in range(width) if j not in taken]
    if not value_cols:
        raise fail(path, "no value columns left after the time and joint columns")
    where = table.where()
    metadata = dict(metadata or {})
    if time_column is not None:
        times = table.data[:, index[time_column]]
        check_times(path, times, where)
    else:
        rate = check_rate(path, rate if rate is not None else (table.rate or DEFAULT_RATE))
        times = uniform_times(table.data.shape[0], rate)
        metadata["rate"] = rate
    values = table.data[:, value_cols]
    value_names = [names[j] for j in value_cols]
    check_quaternion_channels(path, values, value_names, where)
    return build_demonstration(
        path,
        times=times,
        values=values,
        channels=tuple(value_names),
        joints=table.data[:, joint_cols] if joint_cols else None,
        joint_names=tuple(names[j] for j in joint_cols) if joint_cols else None,
        scene=scene if scene is not None else {},
        name=name if name is not None else path.stem,
        metadata=reader_metadata(source or path, fmt, metadata),
    )


def read_csv(path: Path, **options: Any) -> Demonstration:
    """Read a ``.csv`` demonstration (see the module docstring)."""
    return demonstration_from_table(read_csv_table(path), fmt="csv", **options)


def read_whitespace(path: Path, **options: Any) -> Demonstration:
    """Read a whitespace-separated ``.txt``/``.dat`` demonstration."""
    return demonstration_from_table(read_whitespace_table(path), fmt="text", **options)


# -- writers ---------------------------------------------------------------------------------
def _format_row(row: np.ndarray, sep: str) -> str:
    return sep.join(repr(v) for v in row.tolist())


def _check_plain(path: Path, demo: Demonstration, what: str) -> None:
    if demo.joints is not None or len(demo.scene):
        raise fail(
            path,
            f"{what} holds only times and channels; demonstration {demo.name!r} also has "
            "joints or a scene: save it as .npz, .json (manifest) or a bag",
        )


def csv_text(path: Path, demo: Demonstration, joints: bool = False) -> str:
    """CSV text: a ``t`` column, the channels (and the joint columns when ``joints``)."""
    names = ["t", *demo.channels, *(demo.joint_names or () if joints else ())]
    if len(set(names)) != len(names) or "time" in names:
        raise fail(path, f"CSV columns must be unique and not 'time': {' '.join(names)}")
    parts = [demo.times[:, None], demo.values]
    if joints and demo.joints is not None:
        parts.append(demo.joints)
    data = np.hstack(parts)
    lines = [",".join(names), *(_format_row(row, ",") for row in data)]
    return "\n".join(lines) + "\n"


def write_csv(demo: Demonstration, path: Path) -> None:
    """Write ``demo`` as CSV (times exact, shortest round-trip float text)."""
    _check_plain(path, demo, "CSV")
    write_text_atomic(path, csv_text(path, demo))


def write_whitespace(demo: Demonstration, path: Path) -> None:
    """Write ``demo`` as whitespace text with ``# channels``/``# rate`` directives.

    When the times are exactly ``k / rate`` the rate is written; otherwise a ``t`` column is
    added (and named in ``# channels``) so the times still read back exactly.
    """
    _check_plain(path, demo, "whitespace text")
    rate = round(demo.rate, 6) if demo.n_steps > 1 else DEFAULT_RATE
    header = []
    if np.array_equal(demo.times, uniform_times(demo.n_steps, rate)):
        names, data = list(demo.channels), demo.values
        header.append(f"# rate: {rate!r}")
    else:
        names, data = ["t", *demo.channels], np.hstack([demo.times[:, None], demo.values])
    if any(" " in n or not n for n in names) or len(set(names)) != len(names):
        raise fail(path, "text channel names must be unique and contain no spaces")
    header.insert(0, "# channels: " + " ".join(names))
    body = [_format_row(row, " ") for row in data]
    write_text_atomic(path, "\n".join([*header, *body]) + "\n")
