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

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import write_text_atomic
from demoskill.demo import Demonstration
from demoskill.io._common import (
    DEFAULT_RATE,
    build_demonstration,
    check_names,
    check_quaternion_channels,
    check_rate,
    check_times,
    fail,
    parse_number,
    read_text,
    reader_metadata,
    uniform_times,
)

#: Column names recognised as the time column of a table, in order of preference.
TIME_COLUMNS = ("t", "time")


@dataclass(frozen=True)
class Table:
    """Numbers read from a text file: ``data`` (n_rows, n_columns) and where they came from."""

    path: Path
    names: tuple[str, ...] | None
    data: np.ndarray
    lines: tuple[int, ...]
    rate: float | None = None

    def where(self) -> list[str]:
        return [f"line {n}" for n in self.lines]


def _parse_rows(path: Path, rows: list[tuple[int, list[str]]], width: int | None) -> Table:
    """Rows of tokens -> a float table; ``width`` is the expected number of columns."""
    if not rows:
        raise fail(path, "no data rows")
    if width is None:
        width = len(rows[0][1])
    data = np.empty((len(rows), width))
    for r, (line, tokens) in enumerate(rows):
        if len(tokens) != width:
            raise fail(
                path, f"line {line} has {len(tokens)} values; expected {width} like the rows before"
            )
        for c, token in enumerate(tokens):
            data[r, c] = parse_number(path, token, f"line {line}, column {c + 1}")
    return Table(path, None, data, tuple(line for line, _ in rows))


def read_whitespace_table(path: Path) -> Table:
    """Parse a headerless whitespace-separated text file (``#`` comments, directives)."""
    rows: list[tuple[int, list[str]]] = []
    names: tuple[str, ...] | None = None
    rate: float | None = None
    for number, line in enumerate(read_text(path).splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            key, _, value = stripped[1:].partition(":")
            if key.strip() == "channels" and not rows:
                names = check_names(path, value.split(), f"line {number}: channels")
            elif key.strip() == "rate" and not rows:
                rate = check_rate(path, value.strip())
            continue
        rows.append((number, stripped.split()))
    table = _parse_rows(path, rows, None if names is None else len(names))
    if names is not None and table.data.shape[1] != len(names):
        raise fail(path, f"{len(names)} channel names for {table.data.shape[1]} columns")
    return Table(path, names, table.data, table.lines, rate)


def read_csv_table(path: Path) -> Table:
    """Parse a CSV file whose first non-empty row names the columns."""
    try:
        records = list(csv.reader(io.StringIO(read_text(path)), skipinitialspace=True))
    except csv.Error as exc:
        raise fail(path, f"not valid CSV: {exc}") from None
    numbered = [
        (number, [cell.strip() for cell in row])
        for number, row in enumerate(records, start=1)
        if any(cell.strip() for cell in row) and not row[0].lstrip().startswith("#")
    ]
    if not numbered:
        raise fail(path, "empty file: expected a header row of channel names")
    header_line, header = numbered[0]
    names = check_names(path, header, f"header (line {header_line})")
    if all(_is_number(name) for name in names):
        raise fail(
            path,
            f"line {header_line} holds numbers, not channel names; a CSV file needs a header "
            "row (headerless data goes in .txt/.dat)",
        )
    table = _parse_rows(path, numbered[1:], len(names))
    return Table(path, names, table.data, table.lines)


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
