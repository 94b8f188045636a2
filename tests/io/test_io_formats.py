"""npz, csv, whitespace text and JSON manifests: exact round trips, folders, named faults."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io import (
    demonstration_files,
    load_demonstration,
    load_demonstrations,
    save_demonstration,
)

CHANNELS = ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")


def _values(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.column_stack([rng.normal(size=(n, 3)) * 1e3, q, rng.uniform(size=n) * 1e-7])


def _full(rng: np.random.Generator) -> Demonstration:
    return Demonstration(
        np.cumsum(rng.uniform(1e-4, 0.3, size=40)) - 5.0,
        _values(rng, 40),
        CHANNELS,
        joints=rng.normal(size=(40, 2)),
        joint_names=("shoulder", "elbow"),
        scene={
            "block": {"position": [0.1, 0.2, 0.3], "orientation": [0, 0, 0, 1]},
            "bin": [1, 2, 3],
        },
        name="full",
        metadata={"task": "pick", "nested": {"a": [1, 2]}},
    )


def _stored(demo: Demonstration) -> dict:
    return {k: v for k, v in demo.metadata.items() if k not in ("source", "format")}


def _assert_same(back: Demonstration, demo: Demonstration) -> None:
    np.testing.assert_array_equal(back.times, demo.times)
    np.testing.assert_array_equal(back.values, demo.values)
    assert back.channels == demo.channels
    if demo.joints is None:
        assert back.joints is None
    else:
        np.testing.assert_array_equal(back.joints, demo.joints)
        assert back.joint_names == demo.joint_names
    assert back.scene == demo.scene
    assert back.name == demo.name


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_complete_formats_round_trip_exactly(tmp_path, rng, suffix):
    demo = _full(rng)
    save_demonstration(demo, tmp_path / f"full{suffix}")
    back = load_demonstration(tmp_path / f"full{suffix}")
    _assert_same(back, demo)
    assert _stored(back) == _stored(demo)
    assert back.metadata["source"] == str(tmp_path / f"full{suffix}")


@pytest.mark.parametrize("suffix", [".csv", ".txt", ".dat"])
@pytest.mark.parametrize("uniform", [True, False])
def test_tables_round_trip_exactly(tmp_path, rng, suffix, uniform):
    times = np.arange(30) / 10.0 if uniform else np.cumsum(rng.uniform(1e-3, 1.0, 30))
    demo = Demonstration(times, _values(rng, 30), CHANNELS, name="t1")
    save_demonstration(demo, tmp_path / f"t1{suffix}")
    back = load_demonstration(tmp_path / f"t1{suffix}")
    _assert_same(back, demo)
    if uniform and suffix != ".csv":
        assert back.metadata["rate"] == 10.0


def test_tables_refuse_what_they_cannot_hold_and_write_nothing(tmp_path, rng):
    with pytest.raises(DemoFormatError, match=r"holds only times and channels.*\.npz"):
        save_demonstration(_full(rng), tmp_path / "full.csv")
    with pytest.raises(DemoFormatError, match=r"cannot write format '\.xlsx'"):
        save_demonstration(_full(rng), tmp_path / "full.xlsx")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_old_file(tmp_path, rng):
    demo = _full(rng)
    save_demonstration(demo, tmp_path / "d.npz")
    before = (tmp_path / "d.npz").read_bytes()
    bad = demo.replace(metadata={"x": object()})
    with pytest.raises(DemoFormatError, match="cannot be written as JSON"):
        save_demonstration(bad, tmp_path / "d.npz")
    assert (tmp_path / "d.npz").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]


def test_csv_header_time_column_and_rate(tmp_path):
    (tmp_path / "a.csv").write_text("time,a,b\n0.0,1,2\n0.5,3,4\n\n1.5,5,6\n")
    demo = load_demonstration(tmp_path / "a.csv")
    assert demo.channels == ("a", "b") and demo.times.tolist() == [0.0, 0.5, 1.5]
    assert "rate" not in demo.metadata
    (tmp_path / "b.csv").write_text("a, b\n1, 2\n3, 4\n")
    demo = load_demonstration(tmp_path / "b.csv", rate=4.0)
    assert demo.times.tolist() == [0.0, 0.25] and demo.metadata["rate"] == 4.0
    picked = load_demonstration(tmp_path / "b.csv", channels=["b"])
    assert picked.channels == ("b",) and picked.values[:, 0].tolist() == [2.0, 4.0]


def test_text_channels_option_and_default_rate(tmp_path):
    (tmp_path / "m.txt").write_text("1 2 3\n4 5 6\n")
    demo = load_demonstration(tmp_path / "m.txt", channels=["p", "q", "r"])
    assert demo.channels == ("p", "q", "r")
    assert demo.times.tolist() == [0.0, 0.1] and demo.metadata["rate"] == 10.0
    assert load_demonstration(tmp_path / "m.txt").channels == ("c0", "c1", "c2")


def test_manifest_over_headerless_text(tmp_path):
    (tmp_path / "raw.dat").write_text("0.1 0.2 5\n0.3 0.4 6\n0.5 0.6 7\n")
    (tmp_path / "run.json").write_text(
        json.dumps(
            {
                "data": "raw.dat",
                "columns": ["a", "b", "j"],
                "joints": ["j"],
                "rate": 2,
                "scene": {"objects": {"cup": {"position": [0, 0, 1]}}},
                "metadata": {"who": "me"},
            }
        )
    )
    demo = load_demonstration(tmp_path / "run.json")
    assert demo.channels == ("a", "b") and demo.joint_names == ("j",)
    assert demo.joints[:, 0].tolist() == [5.0, 6.0, 7.0]
    assert demo.times.tolist() == [0.0, 0.5, 1.0] and demo.name == "run"
    assert demo.scene.position("cup").tolist() == [0, 0, 1] and demo.metadata["who"] == "me"
    # the folder holds one demonstration: the manifest stands for its data file
    assert [p.name for p in demonstration_files(tmp_path)] == ["run.json"]


def test_folder_loading_is_sorted_and_skips_non_demonstrations(tmp_path, rng):
    for name in ("b2.npz", "a1.csv", "c3.txt"):
        times = np.arange(5) / 10
        save_demonstration(
            Demonstration(times, rng.normal(size=(5, 2)), ("u", "v"), name=name[:2]),
            tmp_path / name,
        )
    (tmp_path / "README.md").write_text("# data\n")
    (tmp_path / "LICENSE-data").write_text("BSD\n")
    (tmp_path / "LICENSE.txt").write_text("BSD\n")
    (tmp_path / "labels.txt").write_text("1 1 2\n")
    (tmp_path / "seg.json").write_text('{"demos": []}')
    (tmp_path / ".hidden.csv").write_text("junk")
    (tmp_path / "labels").mkdir()
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "d.csv").write_text("a\n1\n")
    demos = load_demonstrations(tmp_path)
    assert [d.name for d in demos] == ["a1", "b2", "c3"]
    mixed = load_demonstrations([tmp_path / "c3.txt", str(tmp_path / "sub")])
    assert [d.name for d in mixed] == ["c3", "d"]


def test_empty_folder_and_missing_paths(tmp_path):
    (tmp_path / "README.md").write_text("nothing here")
    with pytest.raises(DemoFormatError, match="no demonstration files in this folder"):
        load_demonstrations(tmp_path)
    with pytest.raises(DemoFormatError, match="no such file or folder"):
        load_demonstration(tmp_path / "nope.csv")
    with pytest.raises(DemoFormatError, match=r"unknown demonstration format '\.md'"):
        load_demonstration(tmp_path / "README.md")


# -- named faults ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("name", "text", "pattern"),
    [
        ("e.txt", "", "no data rows"),
        ("e.csv", "\n\n", "empty file: expected a header row"),
        ("h.csv", "1,2\n3,4\n", "line 1 holds numbers, not channel names"),
        ("r.txt", "1 2 3\n4 5 6\n7 8\n", "line 3 has 2 values; expected 3"),
        ("r.csv", "a,b\n1,2\n3\n", "line 3 has 1 values; expected 2"),
        ("n.txt", "1 2\n3 nan\n", r"line 2, column 2: value 'nan' is not finite"),
        ("i.csv", "a,b\n1,2\n-inf,4\n", r"line 3, column 1: value '-inf' is not finite"),
        ("w.dat", "1 2\n3 x4\n", r"line 2, column 2: 'x4' is not a number"),
        (
            "t.csv",
            "t,a\n0,1\n1,2\n1,3\n",
            r"line 4: times must strictly increase; got 1.0 after 1.0",
        ),
        ("d.csv", "t,a,a\n0,1,2\n", "name 'a' appears twice"),
        ("q.csv", "t,qx,qy,qz,qw\n0,0,0,0,1\n1,0,0,0,2\n", r"line 3: quaternion .* not unit"),
        ("b.txt", "1 2\n\x00\x01", "not a text file"),
        ("u.csv", "a\n\xff", None),
        ("j.json", "{not json", "not valid JSON at line 1"),
        ("k.json", '{"data": "x.csv", "colour": 1}', "unknown manifest field 'colour'"),
        ("m.json", '{"data": "missing.csv"}', "'missing.csv' does not exist next to the manifest"),
        ("o.json", "[1, 2]", 'JSON object with a "data" file entry'),
        ("z.npz", "PK\x03\x04 not really a zip", "not a readable .npz archive"),
    ],
)
def test_bad_files_give_one_named_error(tmp_path, name, text, pattern):
    path = tmp_path / name
    if name == "u.csv":
        path.write_bytes(b"a\n\xff\xfe\n")
        pattern = r"not UTF-8 text \(bad byte at offset 2\)"
    else:
        path.write_text(text)
    with pytest.raises(DemoFormatError, match=pattern) as info:
        load_demonstration(path)
    assert str(info.value).startswith(str(path))


def test_bad_npz_contents_are_named(tmp_path):
    np.savez(tmp_path / "a.npz", times=np.arange(3.0), values=np.ones((3, 2)) * np.nan)
    with pytest.raises(DemoFormatError, match="array 'values': row 0 is not finite"):
        load_demonstration(tmp_path / "a.npz")
    np.savez(tmp_path / "b.npz", values=np.ones((3, 2)))
    with pytest.raises(DemoFormatError, match="missing array 'times'"):
        load_demonstration(tmp_path / "b.npz")
    np.savez(tmp_path / "c.npz", times=np.array([0.0, 2.0, 1.0]), values=np.ones((3, 2)))
    with pytest.raises(DemoFormatError, match="row 2: times must strictly increase"):
        load_demonstration(tmp_path / "c.npz")
    np.savez(tmp_path / "d.npz", times=np.arange(3.0), values=np.ones((2, 2)))
    with pytest.raises(DemoFormatError, match=r"d\.npz: .*3 time stamps for 2 rows"):
        load_demonstration(tmp_path / "d.npz")


FINITE = st.floats(allow_nan=False, allow_infinity=False, width=64)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from([".npz", ".csv", ".txt", ".json", ".bag"]),
    st.integers(1, 12),
    st.integers(1, 4),
    st.data(),
)
def test_round_trip_property(suffix, n_steps, n_dims, data):
    """Any finite values (subnormals, -0.0, 1e308) and any increasing times read back bit-exact."""
    values = data.draw(arrays(float, (n_steps, n_dims), elements=FINITE))
    steps = data.draw(arrays(float, n_steps, elements=st.floats(1e-6, 1e3)))
    times = np.cumsum(steps) - data.draw(st.floats(-1e3, 1e3))
    assume(np.all(np.diff(times) > 0))
    demo = Demonstration(times, values, tuple(f"ch{j}" for j in range(n_dims)), name="p")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"p{suffix}"
        save_demonstration(demo, path)
        back = load_demonstration(path)
    np.testing.assert_array_equal(back.times, demo.times)
    np.testing.assert_array_equal(back.values, demo.values)
    assert back.channels == demo.channels and back.name == "p"
