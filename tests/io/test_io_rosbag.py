"""ROS 1 and ROS 2 bags: exact round trips, mappings over standard and custom messages,
alignment of streams at different rates, and every fault named."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from bagtools import (
    JOINT_ORDER,
    ROBOT_MAPPING,
    START_S,
    gripper_at,
    joints_at,
    pose_at,
    strip_definitions,
    write_msg_files,
    write_robot_bag,
)

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io import load_demonstration, load_demonstrations, save_demonstration
from demoskill.io.mapping import load_mapping

BOTH = pytest.mark.parametrize("robot_bag", ["ros1", "ros2"], indirect=True)


def _demo(rng: np.random.Generator) -> Demonstration:
    t = np.cumsum(rng.uniform(0.01, 0.2, size=25)) + 0.123456789
    q = rng.normal(size=(25, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    values = np.column_stack([rng.normal(size=(25, 3)), q, rng.integers(0, 2, 25)])
    return Demonstration(
        t,
        values,
        ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper"),
        joints=rng.normal(size=(25, 7)),
        joint_names=tuple(f"panda_joint{i}" for i in range(1, 8)),
        scene={"block": {"position": [0.5, 0.0, 0.02], "orientation": [0, 0, 0, 1]}},
        name="demo",
        metadata={"operator": "test", "trial": 3},
    )


@pytest.mark.parametrize("name", ["demo.bag", "demo"])
def test_bag_round_trip_is_exact(tmp_path, rng, name):
    demo = _demo(rng)
    save_demonstration(demo, tmp_path / name)
    back = load_demonstration(tmp_path / name)
    np.testing.assert_array_equal(back.times, demo.times)
    np.testing.assert_array_equal(back.values, demo.values)
    np.testing.assert_array_equal(back.joints, demo.joints)
    assert back.channels == demo.channels and back.joint_names == demo.joint_names
    assert back.scene == demo.scene and back.name == "demo"
    assert {k: v for k, v in back.metadata.items() if k not in ("source", "format")} == {
        "operator": "test",
        "trial": 3,
    }
    assert back.metadata["format"] == ("ros1" if name.endswith(".bag") else "ros2")
    assert [p.name for p in tmp_path.iterdir()] == [name]  # no temporary left behind


def test_bag_overwrite_replaces_old_ros2_folder(tmp_path, rng):
    demo = _demo(rng)
    save_demonstration(demo, tmp_path / "b")
    save_demonstration(
        demo.replace(values=demo.values * 0 + 0.5 * (demo.values != 0)), tmp_path / "b"
    )
    assert load_demonstration(tmp_path / "b").values.max() == 0.5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]


@BOTH
def test_mapping_reads_standard_and_custom_messages(robot_bag):
    demo = load_demonstration(robot_bag, mapping=ROBOT_MAPPING)
    assert demo.channels == ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper", "a1", "a2")
    # time base: the /ee_pose stamps (30 Hz) inside the span every stream covers (to 1.9 s)
    expected_t = np.arange(58) / 30
    np.testing.assert_allclose(demo.times, expected_t, atol=1e-9)
    position, quaternion = pose_at(demo.times)
    np.testing.assert_allclose(demo.select(["x", "y", "z"]), position, atol=1e-9)
    np.testing.assert_allclose(demo.select(["qx", "qy", "qz", "qw"]), quaternion, atol=1e-9)
    # 10 Hz gripper interpolated linearly between its samples
    grip_t = np.arange(20) / 10
    np.testing.assert_allclose(
        demo.channel("gripper"), np.interp(demo.times, grip_t, gripper_at(grip_t)), atol=1e-12
    )
    np.testing.assert_allclose(demo.channel("a1"), demo.times, atol=1e-9)
    # JointState recorded as j3 j1 j2, selected by name as j1 j2 j3
    assert demo.joint_names == ("j1", "j2", "j3") and JOINT_ORDER != demo.joint_names
    np.testing.assert_allclose(demo.joints, joints_at(demo.times), atol=1e-9)
    assert demo.scene.position("cup").tolist() == [0.4, -0.2, 0.05]
    assert demo.scene["cup"].orientation.tolist() == [0, 0, 1, 0]
    assert demo.metadata["time_origin_ns"] == START_S * 10**9


@BOTH
def test_uniform_time_base_interpolates_quaternions_by_slerp(robot_bag):
    demo = load_demonstration(robot_bag, mapping=ROBOT_MAPPING, rate=25.0)
    np.testing.assert_allclose(np.diff(demo.times), 0.04, atol=1e-9)
    assert demo.times[-1] == pytest.approx(1.88, abs=1e-9)
    q = demo.select(["qx", "qy", "qz", "qw"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(q, pose_at(demo.times)[1], atol=1e-9)  # slerp of a steady turn
    np.testing.assert_allclose(demo.channel("x"), demo.times, atol=1e-9)


def test_mapping_from_yaml_file_and_per_object_topics(tmp_path, robot_bag):
    mapping = tmp_path / "mapping.yaml"
    mapping.write_text(
        "channels:\n"
        "  - topic: /ee_pose\n    field: pose.position\n"
        "  - /joint_states:position\n"
        "objects:\n  tool: {topic: /ee_pose, field: pose}\n"
        "time_base: /joint_states\n"
    )
    demo = load_demonstration(robot_bag, mapping=mapping)
    assert demo.channels == ("x", "y", "z", "position_0", "position_1", "position_2")
    assert demo.n_steps == 197  # the 100 Hz stamps up to the last pose at 59/30 s
    np.testing.assert_allclose(
        demo.select(["position_1"])[:, 0], joints_at(demo.times)[:, 0], atol=1e-9
    )
    np.testing.assert_allclose(demo.scene.position("tool"), [0, 0, 0.5])


def test_ros2_custom_types_from_msg_files(tmp_path):
    bag = write_robot_bag(tmp_path / "old", ros2=True)
    strip_definitions(bag)
    with pytest.raises(DemoFormatError, match=r"my_msgs/msg/\w+ is not defined.*msg_files"):
        load_demonstration(bag, mapping=ROBOT_MAPPING)
    files = write_msg_files(tmp_path / "defs")
    demo = load_demonstration(bag, mapping=ROBOT_MAPPING, msg_files=files)
    assert demo.scene.names == ("block", "cup")
    # the mapping file may name them too, relative to itself
    mapping = dict(ROBOT_MAPPING, msg_files=[str(f.relative_to(tmp_path)) for f in files])
    (tmp_path / "m.json").write_text(json.dumps(mapping))
    again = load_demonstration(bag, mapping=tmp_path / "m.json")
    np.testing.assert_array_equal(again.values, demo.values)


def test_bag_folder_listing_and_manifest(tmp_path):
    write_robot_bag(tmp_path / "b_ros2", ros2=True)
    write_robot_bag(tmp_path / "a.bag", ros2=False)
    (tmp_path / "a.json").write_text(
        json.dumps({"data": "a.bag", "mapping": ROBOT_MAPPING, "scene": {"x": [1, 2, 3]}})
    )
    # the manifest stands for a.bag; the ROS 2 folder needs the mapping
    (demo,) = load_demonstrations([tmp_path / "a.json"])
    assert demo.scene.names == ("x",) and demo.name == "a"
    demos = load_demonstrations(tmp_path, mapping=ROBOT_MAPPING)
    assert [d.name for d in demos] == ["a", "b_ros2"]


# -- faults ------------------------------------------------------------------------------------
def _faulty(tmp_path: Path, topic: str, index: int, change) -> Path:
    def edit(t, i, message):
        return change(message) if (t, i) == (topic, index) else message

    return write_robot_bag(tmp_path / "bad.bag", ros2=False, edit=edit)


def _set_stamp(message, ns):
    message.header.stamp.sec, message.header.stamp.nanosec = divmod(ns, 10**9)
    return message


@pytest.mark.parametrize(
    ("topic", "index", "change", "pattern"),
    [
        (
            "/ee_pose",
            7,
            lambda m: (setattr(m.pose.orientation, "w", 3.0), m)[1],
            r"topic /ee_pose: message 7 \(t=1000\.233 s\): quaternion qx\.\.qw .* not unit",
        ),
        (
            "/ee_pose",
            4,
            lambda m: (setattr(m.pose.position, "y", float("nan")), m)[1],
            r"topic /ee_pose: message 4 \(t=1000\.133 s\): field 'pose': value 'y' is not finite",
        ),
        (
            "/ee_pose",
            9,
            lambda m: _set_stamp(m, START_S * 10**9),
            r"topic /ee_pose: message 9 \(t=1000\.000 s\): times must strictly increase; "
            r"got 1000\.0 after",
        ),
        (
            "/gripper",
            3,
            lambda m: (setattr(m.actual, "positions", np.zeros(3)), m)[1],
            r"topic /gripper: message 3: field 'actual.positions' has 3 values; expected 2",
        ),
        (
            "/joint_states",
            2,
            lambda m: (setattr(m, "name", ["j3", "jx", "j2"]), m)[1],
            r"topic /joint_states: message 2: no 'j1' in 'name' \(names: j3 jx j2\)",
        ),
        (
            "/world",
            0,
            lambda m: (setattr(m.objects[1].pose.orientation, "z", 0.5), m)[1],
            r"topic /world: message 0: objects\[1\]\.pose: orientation .* not a unit quaternion",
        ),
    ],
)
def test_bag_faults_are_named(tmp_path, topic, index, change, pattern):
    bag = _faulty(tmp_path, topic, index, change)
    with pytest.raises(DemoFormatError, match=pattern) as info:
        load_demonstration(bag, mapping=ROBOT_MAPPING)
    assert str(info.value).startswith(str(bag))


def test_missing_topics_fields_and_mappings_are_named(tmp_path):
    bag = write_robot_bag(tmp_path / "r.bag", ros2=False, skip=("/gripper",))
    with pytest.raises(
        DemoFormatError, match=r"topic /gripper is not in the bag \(topics: /ee_pose "
    ):
        load_demonstration(bag, mapping=ROBOT_MAPPING)
    typo = {"channels": [{"topic": "/ee_pose", "field": "pose.positon"}]}
    with pytest.raises(
        DemoFormatError, match=r"no field 'positon' in pose \(fields: position, orientation\)"
    ):
        load_demonstration(bag, mapping=typo)
    with pytest.raises(
        DemoFormatError, match="no mapping given and not a bag written by demoskill"
    ):
        load_demonstration(bag)
    with pytest.raises(DemoFormatError, match="unknown mapping key 'chanels'"):
        load_mapping({"chanels": []})
    with pytest.raises(DemoFormatError, match=r"channels\[0\]: unknown key 'feild'"):
        load_mapping({"channels": [{"topic": "/a", "feild": "x"}]})
    names = {"channels": [{"topic": "/ee_pose", "field": "pose", "names": ["a", "b"]}]}
    with pytest.raises(DemoFormatError, match="has 7 values but the mapping names 2"):
        load_demonstration(bag, mapping=names)


@pytest.mark.parametrize("suffix", [".bag", ""])
def test_garbage_bags_are_format_errors(tmp_path, suffix):
    path = tmp_path / ("x" + suffix)
    if suffix:
        path.write_bytes(b"#ROSBAG V2.0\n" + bytes(range(256)) * 3)
    else:
        path.mkdir()
        (path / "metadata.yaml").write_text("rosbag2_bagfile_information: {version: 9}\n")
    with pytest.raises(DemoFormatError, match=r"not a readable ROS|damaged ROS bag") as info:
        load_demonstration(path, mapping=ROBOT_MAPPING)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("name", ["bad.bag", "bad", "bad.json"])
def test_failed_writes_leave_nothing_behind(tmp_path, rng, name):
    demo = _demo(rng).replace(metadata={"not json": {1, 2}})
    with pytest.raises(DemoFormatError, match="cannot be written as JSON"):
        save_demonstration(demo, tmp_path / name)
    assert list(tmp_path.iterdir()) == []
