"""Helpers shared by the readers and writers: errors naming the file, validation, text."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._archive import ArchiveError, load_arrays
from demoskill.demo import QUATERNION_CHANNELS, QUATERNION_NORM_TOLERANCE, Demonstration
from demoskill.exceptions import DemoFormatError, InvalidDemonstrationError

#: Metadata keys the readers add (where the data came from); writers do not store them.
READER_METADATA_KEYS = ("source", "format")

#: Rate assumed for files that carry no time stamps, in Hz (the paper's 10 Hz).
DEFAULT_RATE = 10.0

#: Largest plausible magnitude of a number read from a recording, by what it is, with its
#: unit and description. A value beyond it is a damaged file (a flipped exponent bit turns
#: 0.9 into 9e78), not a measurement: 32 turns of a joint (a multi-turn wrist stays far
#: below), a kilometre from the base, and 1e9 for any other number (quaternions are held to
#: unit norm instead).
PLAUSIBLE_BOUNDS: dict[str, tuple[float, str, str]] = {
    "joint": (64 * math.pi, "rad", "joint position (32 turns)"),
    "position": (1e3, "m", "position"),
    "value": (1e9, "", "recorded number"),
}


def fail(path: str | Path, what: str) -> DemoFormatError:
    """A :class:`DemoFormatError` whose message starts with the file name."""
    return DemoFormatError(f"{path}: {what}")


def read_npz_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of the ``.npz`` archive ``path``, without pickles and within
    :func:`demoskill.limits.max_archive_bytes` unpacked (:func:`demoskill._archive.load_arrays`);
    any problem is one :class:`DemoFormatError` naming the file."""
    try:
        with open(path, "rb") as handle:
            if handle.read(6) == b"\x93NUMPY":
                raise fail(path, "not an .npz archive (a single .npy array)")
            handle.seek(0)
            return load_arrays(handle)
    except ArchiveError as exc:
        raise fail(path, str(exc)) from None
    except OSError as exc:
        raise fail(path, f"cannot read: {exc.strerror or exc}") from None


def build_demonstration(path: str | Path, **fields: Any) -> Demonstration:
    """Create a :class:`Demonstration`, turning a validation error into one naming ``path``."""
    try:
        return Demonstration(**fields)
    except InvalidDemonstrationError as exc:
        raise fail(path, str(exc)) from None


def reader_metadata(path: str | Path, fmt: str, stored: Mapping[str, Any] | None = None) -> dict:
    """``stored`` metadata plus where it was read from."""
    return {**dict(stored or {}), "source": str(path), "format": fmt}


def stored_metadata(demo: Demonstration) -> dict[str, Any]:
    """The metadata a writer stores: everything but the reader-added keys."""
    return {k: v for k, v in demo.metadata.items() if k not in READER_METADATA_KEYS}


def metadata_json(path: str | Path, data: Any) -> str:
    """``json.dumps(data)``, or a :class:`DemoFormatError` naming what cannot be stored."""
    try:
        return json.dumps(data, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise fail(path, f"metadata/scene cannot be written as JSON: {exc}") from None


def check_rate(path: str | Path, rate: Any) -> float:
    """A positive, finite sampling rate in Hz."""
    try:
        value = float(rate)
    except (TypeError, ValueError):
        raise fail(path, f"rate must be a number of Hz; got {rate!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise fail(path, f"rate must be a positive number of Hz; got {rate!r}")
    return value


def uniform_times(n_steps: int, rate: float) -> np.ndarray:
    """``k / rate`` for ``k = 0 .. n_steps - 1`` (seconds): the time base of unstamped rows."""
    return np.arange(n_steps) / rate


def check_times(path: str | Path, times: np.ndarray, where: Sequence[str]) -> None:
    """Finite, strictly increasing ``times``; ``where[i]`` names sample ``i`` in messages."""
    bad = np.flatnonzero(~np.isfinite(times))
    if bad.size:
        raise fail(path, f"{where[bad[0]]}: time is not finite ({float(times[bad[0]])!r})")
    steps = np.flatnonzero(np.diff(times) <= 0)
    if steps.size:
        i = int(steps[0]) + 1
        raise fail(
            path,
            f"{where[i]}: times must strictly increase; got {float(times[i])!r} after "
            f"{float(times[i - 1])!r}",
        )


def check_plausible(
    path: str | Path,
    values: np.ndarray,
    names: Sequence[str],
    kinds: Sequence[str],
    where: Sequence[str],
) -> None:
    """Every column of ``values`` finite and within :data:`PLAUSIBLE_BOUNDS` of its kind.

    ``where[i]`` names row ``i`` (topic, message index and time for a bag).
    """
    bounds = np.array([PLAUSIBLE_BOUNDS.get(k, PLAUSIBLE_BOUNDS["value"])[0] for k in kinds])
    finite = np.isfinite(values)
    bad = ~finite | (np.abs(np.where(finite, values, 0.0)) > bounds)
    if not bad.any():
        return
    row, column = (int(i[0]) for i in np.nonzero(bad))
    value = float(values[row, column])
    if not np.isfinite(value):
        raise fail(path, f"{where[row]}: value {names[column]!r} is not finite ({value!r})")
    bound, unit, what = PLAUSIBLE_BOUNDS.get(kinds[column], PLAUSIBLE_BOUNDS["value"])
    raise fail(
        path,
        f"{where[row]}: {names[column]} = {value:.6g} is implausible for a {what} "
        f"(|value| <= {bound:.4g}{' ' + unit if unit else ''}; docs/formats.md); the recording "
        "is damaged there",
    )


def check_quaternion_channels(
    path: str | Path, values: np.ndarray, channels: Sequence[str], where: Sequence[str]
) -> None:
    """Unit-norm rows in the ``qx qy qz qw`` channels, if all four are present."""
    if not all(c in channels for c in QUATERNION_CHANNELS):
        return
    q = values[:, [list(channels).index(c) for c in QUATERNION_CHANNELS]]
    norms = np.linalg.norm(q, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
    if bad.size:
        i = int(bad[0])
        raise fail(
            path,
            f"{where[i]}: quaternion qx qy qz qw = {q[i].tolist()} is not unit "
            f"(norm {norms[i]:.6g}; tolerance {QUATERNION_NORM_TOLERANCE})",
        )


def read_text(path: Path) -> str:
    """The UTF-8 text of ``path``, or a :class:`DemoFormatError` (missing, binary, ...)."""
    with text_lines(path) as lines:
        return "\n".join(line for _, line in lines)


@contextlib.contextmanager
def text_lines(path: Path) -> Iterator[Iterator[tuple[int, str]]]:
    """The lines of UTF-8 text file ``path``, numbered from 1, read one at a time.

    Lines end at ``\n``, ``\r\n`` or ``\r`` (the terminator is removed; a byte-order mark
    too). A byte that is not UTF-8, a NUL byte or a read error is a :class:`DemoFormatError`
    naming the line.
    """
    try:
        handle = open(path, "rb")
    except OSError as exc:
        raise fail(path, f"cannot read: {exc.strerror or exc}") from None
    with handle:
        yield _numbered_lines(path, handle)


def _numbered_lines(path: Path, handle: Any) -> Iterator[tuple[int, str]]:
    number, offset = 0, 0
    try:
        for raw in handle:
            body = raw.rstrip(b"\r\n") if raw.endswith(b"\n") else raw.rstrip(b"\r")
            for part in body.split(b"\r") if b"\r" in body else (body,):
                number += 1
                yield number, _decode_line(path, part, number, offset)
                offset += len(part) + 1
            offset += len(raw) - len(body) - 1
    except OSError as exc:
        raise fail(path, f"line {number + 1}: cannot read: {exc.strerror or exc}") from None


def _decode_line(path: Path, data: bytes, number: int, offset: int) -> str:
    try:
        line = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise fail(
            path, f"line {number}: not UTF-8 text (bad byte at offset {offset + exc.start})"
        ) from None
    if "\x00" in line:
        at = offset + len(line[: line.index(chr(0))].encode("utf-8"))
        raise fail(path, f"line {number}: not a text file (NUL byte at offset {at})")
    return line.removeprefix("\ufeff") if number == 1 else line


class RowNames(Sequence[str]):
    """``template.format(numbers[i])`` for row ``i``, made when a message asks for it: an
    error names one row, so millions of row names are never built."""

    def __init__(self, numbers: Sequence[int] | np.ndarray, template: str) -> None:
        self.numbers = numbers
        self.template = template

    def __len__(self) -> int:
        return len(self.numbers)

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        return self.template.format(int(self.numbers[i]))


def parse_number(path: str | Path, token: str, where: str) -> float:
    """``float(token)``, finite, or a :class:`DemoFormatError` naming ``where``."""
    try:
        value = float(token)
    except ValueError:
        raise fail(path, f"{where}: {token.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise fail(path, f"{where}: value {token.strip()!r} is not finite (NaN or inf)")
    return value


def check_names(path: str | Path, names: Sequence[Any], what: str) -> tuple[str, ...]:
    """Non-empty, unique string names."""
    if isinstance(names, str) or not isinstance(names, Sequence):
        raise fail(path, f"{what} must be a list of names; got {names!r}")
    for name in names:
        if not isinstance(name, str) or not name.strip():
            raise fail(path, f"{what}: every name must be a non-empty string; got {name!r}")
    seen = set()
    for name in names:
        if name in seen:
            raise fail(path, f"{what}: name {name!r} appears twice")
        seen.add(name)
    return tuple(names)


def load_yaml(text: str, where: str | Path) -> Any:
    """Parse YAML ``text`` (safe types only), refusing aliases.

    Aliases (``*name``) are what a "billion laughs" file multiplies: a 600-byte mapping of
    nested aliases expands to gigabytes. A mapping or bag metadata never needs them, so the
    event stream is scanned first and the first alias is refused, with its line.

    Raises
    ------
    DemoFormatError
        Naming ``where`` and the line of the alias or of the syntax error.
    """
    from ruamel.yaml import YAML
    from ruamel.yaml.error import MarkedYAMLError, YAMLError
    from ruamel.yaml.events import AliasEvent

    yaml = YAML(typ="safe")
    try:
        for event in yaml.parse(text):
            if isinstance(event, AliasEvent):
                line = event.start_mark.line + 1 if event.start_mark else "?"
                raise fail(
                    where,
                    f"line {line}: YAML aliases (*{event.anchor}) are not allowed; write the "
                    "value out in full",
                )
        return yaml.load(text)
    except YAMLError as exc:
        if isinstance(exc, MarkedYAMLError) and exc.problem_mark is not None:
            line = exc.problem_mark.line + 1
            raise fail(where, f"not valid YAML at line {line}: {exc.problem}") from None
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise fail(where, f"not valid YAML: {first}") from None
