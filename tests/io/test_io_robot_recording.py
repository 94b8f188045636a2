"""Robot recordings as a real robot writes them (joint states in a shuffled order, a gripper
controller state, a world model of markers with ids and visibility flags, split into parts),
read back through a mapping: exact values, objects by id and visibility, joined parts, names
unique by path, and every error with its fix."""

from __future__ import annotations

import itertools
import json
import os
from pathlib import Path

import numpy as np
import pytest

from demoskill.exceptions import DemoFormatError
from demoskill.io import demonstration_files, load_demonstration, load_demonstrations
from demoskill.io.mapping import load_mapping
from demoskill.io.robot_recording import robot_recording_mapping, write_robot_recording

BOTH = pytest.mark.parametrize("ros2", [False, True], ids=["ros1", "ros2"])
JOINTS = ("shoulder", "elbow", "wrist", "finger")
IDS = {3: "leg", 7: "table"}


def _recording(n: int = 150) -> dict:
    """1.5 s at 100 Hz. Joints and gripper linear in time (interpolation is exact); marker 3
    flagged invisible for the first 0.3 s, marker 7 missing from the first 0.2 s, marker 9
    (not in the mapping) always there; both wanted markers move 1 cm per second in x."""
    t = np.arange(n) / 100.0
    q = np.column_stack([0.1 * t, -0.2 * t + 1.0, 0.3 * t - 3.0, 0.0 * t])
    gripper = 0.08 * t / t[-1]
    positions = np.zeros((n, 3, 3))
    positions[:, 0] = np.column_stack([0.5 + 0.01 * t, 0.1 + 0 * t, 0 * t])
    positions[:, 1] = np.column_stack([0.6 + 0.01 * t, -0.2 + 0 * t, 0.1 + 0 * t])
    positions[:, 2] = [9.0, 9.0, 9.0]
    visible = np.ones((n, 3), bool)
    visible[t < 0.3, 0] = False
    present = np.ones((n, 3), bool)
    present[t < 0.2, 1] = False
    return {
        "times": t,
        "joint_names": JOINTS,
        "joint_positions": q,
        "gripper": gripper,
        "object_ids": [3, 7, 9],
        "object_positions": positions,
        "object_visible": visible,
        "object_present": present,
    }


def _write(tmp_path: Path, ros2: bool, name: str = "run", **changes) -> list[Path]:
    arrays = {**_recording(), **changes}
    return write_robot_recording(tmp_path / (name if ros2 else f"{name}.bag"), ros2=ros2, **arrays)


@BOTH
def test_recording_reads_back_exactly_by_names_ids_and_visibility(tmp_path, ros2):
    (bag,) = _write(tmp_path, ros2)
    mapping = robot_recording_mapping(IDS, ["wrist", "shoulder", "elbow"])
    demo = load_demonstration(bag, mapping=mapping)
    rec = _recording()
    # time base: the 100 Hz joint states inside the span of the 50 Hz gripper state
    np.testing.assert_allclose(demo.times, rec["times"][: demo.n_steps], atol=1e-9)
    assert demo.n_steps == 149
    assert demo.joint_names == ("wrist", "shoulder", "elbow")
    np.testing.assert_array_equal(demo.joints, rec["joint_positions"][:149][:, [2, 0, 1]])
    np.testing.assert_allclose(demo.channel("gripper"), rec["gripper"][:149], atol=1e-12)
    # the first visible (and present) pose of each marker; marker 9 is not asked for
    scene = demo.scene
    assert scene.names == ("leg", "table")
    np.testing.assert_allclose(scene.position("leg"), [0.5 + 0.01 * 0.3, 0.1, 0.0])
    np.testing.assert_allclose(scene.position("table"), [0.6 + 0.01 * 0.2, -0.2, 0.1])
    # without select, the joints are taken by their recorded names, whatever the order
    everything = load_demonstration(bag, mapping=robot_recording_mapping(IDS))
    recorded = everything.joint_names
    assert sorted(recorded) == sorted(JOINTS)
    order = [JOINTS.index(n) for n in recorded]
    np.testing.assert_array_equal(everything.joints, rec["joint_positions"][:149][:, order])


@BOTH
def test_parts_join_into_one_demonstration_with_their_gaps(tmp_path, ros2):
    parts = _write(tmp_path, ros2, parts=3, part_gap=0.2)
    assert [p.name for p in parts] == [f"run_part{k}{'' if ros2 else '.bag'}" for k in (1, 2, 3)]
    mapping = robot_recording_mapping(IDS, list(JOINTS[:3]))
    separate = load_demonstrations(tmp_path, mapping=mapping)
    assert [d.name for d in separate] == ["run_part1", "run_part2", "run_part3"]
    (demo,) = load_demonstrations(tmp_path, mapping=mapping, join=True)
    assert demo.name == "run"
    assert demo.n_steps == sum(d.n_steps for d in separate)
    # the real time between the parts is kept: from each part's last sample to the next one's
    # first (0.2 s not recorded, plus a step or two the 50 Hz gripper state does not cover)
    expected = [
        (b.metadata["time_origin_ns"] - a.metadata["time_origin_ns"]) / 1e9 - a.times[-1]
        for a, b in itertools.pairwise(separate)
    ]
    np.testing.assert_allclose(demo.metadata["join_gaps_s"], expected, atol=1e-12)
    assert all(0.2 < gap < 0.23 for gap in expected)
    rec = _recording()
    rows = np.round(demo.times * 100).astype(int)
    np.testing.assert_allclose(demo.times, rec["times"][rows], atol=1e-9)
    np.testing.assert_array_equal(demo.joints, rec["joint_positions"][rows, :3])
    assert len(demo.metadata["parts"]) == 3
    # the scene is the first part's (both markers are seen there)
    np.testing.assert_allclose(demo.scene.position("leg"), [0.503, 0.1, 0.0])
    # a manifest listing the parts joins them too
    names = [p.name for p in parts]
    (tmp_path / "m.json").write_text(json.dumps({"data": names, "mapping": mapping}))
    joined = load_demonstration(tmp_path / "m.json")
    np.testing.assert_array_equal(joined.joints, demo.joints)
    assert joined.name == "m"
    # the manifest stands for its parts in a folder listing
    assert [p.name for p in demonstration_files(tmp_path)] == ["m.json"]


@BOTH
def test_a_marker_hidden_for_a_whole_part_comes_from_the_other_parts(tmp_path, ros2):
    """The table marker is hidden (flagged or missing) from 0.2 s to the end: the later parts
    never show it, the joined recording's scene is its pose in the first part; a marker that
    no part shows is refused, naming the recording."""
    rec = _recording()
    t = rec["times"]
    visible, present = rec["object_visible"].copy(), rec["object_present"].copy()
    visible[t >= 0.45, 1] = False
    present[t >= 1.0, 1] = False
    parts = _write(
        tmp_path, ros2, parts=3, part_gap=0.05, object_visible=visible, object_present=present
    )
    mapping = robot_recording_mapping(IDS, list(JOINTS[:3]))
    with pytest.raises(DemoFormatError, match=r"object 'table' \(id 7\) is in none"):
        load_demonstration(parts[1], mapping=mapping)  # a part alone has no table
    (demo,) = load_demonstrations(tmp_path, mapping=mapping, join=True)
    assert demo.scene.names == ("leg", "table")
    np.testing.assert_allclose(demo.scene.position("table"), [0.6 + 0.01 * 0.2, -0.2, 0.1])
    assert "scene_missing" not in demo.metadata
    visible[:, 1] = False
    for path in parts:
        path.unlink() if path.is_file() else [f.unlink() for f in path.iterdir()]
    _write(tmp_path, ros2, parts=3, part_gap=0.05, object_visible=visible, object_present=present)
    with pytest.raises(
        DemoFormatError,
        match=r"object 'table' \(id 7\) is in none of its \d+ messages with visible true; .*"
        r"\(nor in the other parts of 'run'\)",
    ):
        load_demonstrations(tmp_path, mapping=mapping, join=True)


def test_gripper_command_and_measurement_are_two_fields(tmp_path):
    rec = _recording()
    command = (rec["times"] > 0.7).astype(float)
    (bag,) = _write(tmp_path, False, gripper_set_point=command)
    mapping = robot_recording_mapping(IDS, ["shoulder"])
    np.testing.assert_allclose(
        load_demonstration(bag, mapping=mapping).channel("gripper"), rec["gripper"][:149]
    )
    mapping = robot_recording_mapping(IDS, ["shoulder"], gripper_field="set_point")
    gripper = load_demonstration(bag, mapping=mapping).channel("gripper")
    # the 50 Hz command interpolated at 100 Hz: the step's two sides exact, one row between
    np.testing.assert_array_equal(gripper[:70], 0.0)
    np.testing.assert_array_equal(gripper[72:], 1.0)


def test_join_refuses_overlapping_or_different_parts(tmp_path):
    rec = _recording()
    first = write_robot_recording(tmp_path / "a" / "x_1.bag", **rec)
    second = write_robot_recording(tmp_path / "a" / "x_2.bag", **{**rec, "times": rec["times"] + 1})
    mapping = robot_recording_mapping(None, ["shoulder"])
    with pytest.raises(DemoFormatError, match=r"x_2\.bag: starts 0\.480 s before .*x_1\.bag ends"):
        load_demonstrations([*first, *second], mapping=mapping, join=True)
    other = robot_recording_mapping(None, ["elbow"])
    (tmp_path / "b").mkdir()
    for k, m in ((1, mapping), (2, other)):
        (tmp_path / "b" / f"y_{k}.json").write_text(
            json.dumps({"data": f"../a/x_{k}.bag", "mapping": m})
        )
    with pytest.raises(DemoFormatError, match=r"joints elbow differ from those of .* \(shoulder\)"):
        load_demonstrations(tmp_path / "b", join=True)


def test_same_file_name_in_two_folders_gets_two_names(tmp_path):
    for folder in ("monday", "tuesday"):
        write_robot_recording(tmp_path / folder / "run.bag", **_recording())
    mapping = robot_recording_mapping(None, ["shoulder"])
    demos = load_demonstrations([tmp_path / "monday", tmp_path / "tuesday"], mapping=mapping)
    assert [d.name for d in demos] == ["monday/run", "tuesday/run"]


# -- errors that say how to fix them ------------------------------------------------------------
def test_stamped_pose_error_says_use_dot_pose(tmp_path):
    (bag,) = _write(tmp_path, False)
    mapping = robot_recording_mapping(IDS)
    mapping["objects"]["pose"] = "pose"
    with pytest.raises(
        DemoFormatError,
        match=r"objects\[\d\]\.pose: expected a Pose or a Point, found "
        r"geometry_msgs/msg/PoseStamped; use 'pose\.pose' \(the Pose inside it\)",
    ):
        load_demonstration(bag, mapping=mapping)


def test_an_id_never_visible_is_named(tmp_path):
    visible = _recording()["object_visible"].copy()
    visible[:, 1] = False
    (bag,) = _write(tmp_path, False, object_visible=visible)
    with pytest.raises(
        DemoFormatError,
        match=r"object 'table' \(id 7\) is in none of its 15 messages with visible true; "
        "remove it from objects.ids",
    ):
        load_demonstration(bag, mapping=robot_recording_mapping(IDS))


@pytest.mark.parametrize(
    ("objects", "pattern"),
    [
        ({"topic": "/w", "field": "o", "id": "id", "ids": {"x": "a"}}, "'x' is not an integer id"),
        ({"topic": "/w", "field": "o", "id": "id", "ids": {1: "a", 2: "a"}}, "given to two ids"),
        ({"topic": "/w", "field": "o", "ids": {1: "a"}}, "give 'id' too"),
        ({"topic": "/w", "field": "o", "name": "n", "id": "id"}, "either 'name'"),
        ({"topic": "/w", "field": "o", "visibel": "v"}, "unknown key 'visibel'"),
    ],
)
def test_object_mapping_errors(objects, pattern):
    with pytest.raises(DemoFormatError, match=pattern):
        load_mapping({"channels": ["/g:x"], "objects": objects})


def test_yaml_alias_bomb_fails_fast_in_one_line(tmp_path):
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for previous, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [{', '.join(['*' + previous] * 9)}]")
    path = tmp_path / "bomb.yaml"
    path.write_text("\n".join(lines) + "\n")
    assert path.stat().st_size < 700  # 9**9 strings once expanded
    with pytest.raises(DemoFormatError) as info:
        load_mapping(path)
    message = str(info.value)
    assert (
        message == f"{path}: line 2: YAML aliases (*a) are not allowed; write the value out in full"
    )


def test_implausible_values_name_the_message(tmp_path):
    rec = _recording()
    q = rec["joint_positions"].copy()
    q[42, 1] = 9e78
    (bag,) = _write(tmp_path, False, joint_positions=q)
    mapping = robot_recording_mapping(IDS, ["shoulder", "elbow"])
    with pytest.raises(
        DemoFormatError,
        match=r"topic /joint_states: message 42 \(t=1700000000\.420 s\): field 'position': "
        r"elbow = 9e\+78 is implausible for a joint position \(32 turns\) "
        r"\(\|value\| <= 201\.1 rad",
    ):
        load_demonstration(bag, mapping=mapping)


def test_flipped_exponent_bit_in_a_ros1_bag_is_caught(tmp_path):
    """A bit flipped in the file, as on a damaged disk: 0.12 rad becomes ~1e307 rad."""
    rec = _recording()
    q = rec["joint_positions"].copy()
    marker = 0.123456789012345
    q[77, 0] = marker
    (bag,) = _write(tmp_path, False, joint_positions=q)
    data = bytearray(bag.read_bytes())
    at = bytes(data).index(np.float64(marker).tobytes())
    data[at + 7] ^= 0x40  # the top exponent bit of the little-endian double: x 2**1024
    bag.write_bytes(bytes(data))
    with pytest.raises(DemoFormatError, match=r"message 77 \(t=1700000000\.770 s\).*shoulder = "):
        load_demonstration(bag, mapping=robot_recording_mapping(None, ["shoulder"]))


def test_bad_ros2_metadata_is_one_line(tmp_path):
    (bag,) = _write(tmp_path, True)
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  version: [1\n")
    with pytest.raises(DemoFormatError) as info:
        load_demonstration(bag, mapping=robot_recording_mapping(IDS))
    assert "\n" not in str(info.value)
    assert str(info.value).startswith(f"{bag / 'metadata.yaml'}: not valid YAML at line 3")
    (bag / "metadata.yaml").write_text("just a string\n")
    with pytest.raises(DemoFormatError, match="expected a 'rosbag2_bagfile_information' mapping"):
        load_demonstration(bag, mapping=robot_recording_mapping(IDS))


def test_symlink_loop_is_reported_as_such(tmp_path):
    os.symlink(tmp_path / "b.bag", tmp_path / "a.bag")
    os.symlink(tmp_path / "a.bag", tmp_path / "b.bag")
    with pytest.raises(DemoFormatError, match=r"a\.bag: a symbolic link loop"):
        load_demonstration(tmp_path / "a.bag")
    os.symlink(tmp_path / "gone.bag", tmp_path / "c.bag")
    with pytest.raises(DemoFormatError, match=r"c\.bag: a symbolic link to .*gone\.bag.*not exist"):
        load_demonstration(tmp_path / "c.bag")


def test_folder_with_other_npz_files_reads_its_recordings(tmp_path):
    (bag,) = _write(tmp_path, False)
    np.savez(tmp_path / "calibration.npz", K=np.eye(3))  # not a demonstration archive
    assert demonstration_files(tmp_path) == [bag]
    (demo,) = load_demonstrations(tmp_path, mapping=robot_recording_mapping(IDS))
    assert demo.name == "run"
    with pytest.raises(DemoFormatError, match="not a demonstration archive"):
        load_demonstration(tmp_path / "calibration.npz")  # named explicitly: an error
