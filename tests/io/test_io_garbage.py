"""Hypothesis-generated garbage: every reader ends in a DemoFormatError (or, for text that
happens to be a valid table, in a valid demonstration), never in another exception."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io import load_demonstration

SUFFIXES = (".npz", ".csv", ".txt", ".dat", ".json", ".bag")
MAPPING = {"channels": [{"topic": "/pose", "field": "pose"}]}

#: Prefixes that get garbage past the first format check of each reader.
MAGIC = {
    ".npz": b"PK\x03\x04",
    ".bag": b"#ROSBAG V2.0\n",
    ".json": b'{"data": ',
    ".csv": b"t,x,y\n",
    ".txt": b"",
    ".dat": b"",
}

TOKENS = st.sampled_from(
    [
        "1",
        "-2.5",
        "1e308",
        "1e999",
        "nan",
        "inf",
        "x",
        "t",
        "time",
        ",",
        " ",
        "\t",
        "\n",
        "#",
        "qx",
        "qw",
        '"',
        "0",
        "0",
        "3.25",
    ]
)


def _load(path: Path) -> None:
    try:
        demo = load_demonstration(path, mapping=MAPPING)
    except DemoFormatError as exc:
        assert str(exc).startswith(str(path))
        return
    assert isinstance(demo, Demonstration)
    assert np.all(np.isfinite(demo.values)) and np.all(np.diff(demo.times) > 0)


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(SUFFIXES), st.booleans(), st.binary(max_size=600))
def test_random_bytes(suffix, magic, data):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"g{suffix}"
        path.write_bytes((MAGIC[suffix] if magic else b"") + data)
        _load(path)


@settings(max_examples=150, deadline=None)
@given(st.sampled_from((".csv", ".txt", ".dat")), st.lists(TOKENS, max_size=60))
def test_random_tables(suffix, tokens):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"g{suffix}"
        path.write_text("".join(tokens))
        _load(path)


@settings(max_examples=40, deadline=None)
@given(st.binary(max_size=400), st.binary(max_size=400))
def test_random_ros2_folders(metadata, database):
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / "bag"
        bag.mkdir()
        (bag / "metadata.yaml").write_bytes(metadata)
        (bag / "bag_0.db3").write_bytes(database)
        _load(bag)
