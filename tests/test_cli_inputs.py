"""The reading options every command shares (cli/info.py): ``--join`` of consecutive parts,
and ``--robot --ee --base --fixed-joint`` turning joint recordings into end-effector poses,
with ``demoskill info`` reporting both."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from demoskill.cli import main
from demoskill.cli.info import add_input_arguments, cartesian_inputs, load_inputs, robot_from_args
from demoskill.exceptions import DemoskillError
from demoskill.io.robot_recording import robot_recording_mapping, write_robot_recording

#: A two-joint arm: shoulder about z at 0.3 m, elbow about y, a 0.5 m forearm to the tool;
#: a continuous wrist roll about the forearm; a camera on a pan joint off the chain.
ARM_URDF = """<?xml version="1.0"?>
<robot name="arm">
  <link name="base"/><link name="upper"/><link name="fore"/><link name="hand"/>
  <link name="tool"/><link name="camera"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
  <joint name="roll" type="continuous"><parent link="fore"/><child link="hand"/>
    <origin xyz="0.5 0 0"/><axis xyz="1 0 0"/><limit velocity="3" effort="1"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="hand"/><child link="tool"/></joint>
  <joint name="pan" type="revolute"><parent link="base"/><child link="camera"/>
    <origin xyz="0 0 1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
</robot>
"""


@pytest.fixture
def recording(tmp_path):
    pytest.importorskip("pinocchio")
    t = np.arange(120) / 100.0
    joints = np.column_stack([0.5 * t, -0.3 * t, -17.0 + 2.0 * t, 0.0 * t])
    write_robot_recording(
        tmp_path / "parts" / "demo.bag",
        t,
        ["roll", "shoulder", "elbow", "pan"],
        joints[:, [2, 0, 1, 3]],
        0.08 * (t > 0.6),
        parts=2,
        part_gap=0.2,
    )
    (tmp_path / "arm.urdf").write_text(ARM_URDF)
    (tmp_path / "m.json").write_text(json.dumps(robot_recording_mapping()))
    return tmp_path


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_input_arguments(parser)
    return parser.parse_args(list(argv))


def test_join_and_robot_options_give_cartesian_demonstrations(recording):
    args = _args(
        str(recording / "parts"),
        "--mapping",
        str(recording / "m.json"),
        "--join",
        "--robot",
        str(recording / "arm.urdf"),
        "--ee",
        "tool",
    )
    (demo,) = load_inputs(args)
    assert demo.name == "demo" and len(demo.metadata["parts"]) == 2
    robot = robot_from_args(args)
    assert robot.joint_names == ("shoulder", "elbow", "roll")
    (cartesian,) = cartesian_inputs([demo], robot)
    assert cartesian.channels == ("x", "y", "z", "qx", "qy", "qz", "qw", "gripper")
    # the tool is 0.5 m out along the forearm: x = 0.5 cos(shoulder) cos(elbow)
    shoulder, elbow = cartesian.joints[:, 0], cartesian.joints[:, 1]
    np.testing.assert_allclose(cartesian.channel("x"), 0.5 * np.cos(shoulder) * np.cos(elbow))
    np.testing.assert_allclose(cartesian.channel("z"), 0.3 - 0.5 * np.sin(elbow), atol=1e-12)


def test_info_prints_parts_and_the_joint_to_pose_status(recording, capsys):
    argv = ["info", str(recording / "parts"), "--mapping", str(recording / "m.json")]
    robot = ["--robot", str(recording / "arm.urdf"), "--ee", "tool"]
    assert main([*argv, "--join", *robot, "--base", "camera", "--fixed-joint", "pan=0.5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split()[:2] == ["demo", "98"]  # 120 rows less 0.2 s and the span ends
    assert lines[3] == "demo: joined 2 parts, gaps 0.22 s"
    assert lines[4] == (
        "robot: arm.urdf, tool in camera: 3 joints shoulder elbow roll* (* continuous)"
    )
    assert lines[5].startswith("demo: joints -> poses: ok (3 joints; reach up to ")
    assert "roll unwrapped [-17, -14.6] rad" in lines[5]
    # a mapping without the joints: the status says what to add
    no_joints = recording / "g.json"
    no_joints.write_text(json.dumps({"channels": robot_recording_mapping()["channels"]}))
    assert main(["info", str(recording / "parts"), "--mapping", str(no_joints), *robot]) == 0
    out = capsys.readouterr().out
    assert "demo_part1: joints -> poses: no: demonstration 'demo_part1' has no joint " in out
    assert "give the bag mapping a 'joints' group" in out


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--ee", "tool"], "--ee needs --robot"),
        (["--robot", "ARM"], "--robot needs --ee"),
        (["--robot", "ARM", "--ee", "tool", "--fixed-joint", "pan"], "expected NAME=VALUE"),
        (["--robot", "ARM", "--ee", "tol"], "no link or frame 'tol' .* did you mean 'tool'"),
        (["--robot", "ARM", "--ee", "tool", "--fixed-joint", "pan=3"], "outside its limits"),
    ],
)
def test_robot_option_errors_are_one_line(recording, capsys, extra, message):
    extra = [str(recording / "arm.urdf") if e == "ARM" else e for e in extra]
    assert main(["info", str(recording / "parts"), *extra]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("demoskill info: error: ")
    with pytest.raises(DemoskillError, match=message):
        robot_from_args(_args(str(recording), *extra))
