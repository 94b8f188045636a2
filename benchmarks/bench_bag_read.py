"""Time to read robot recordings: 24 bags of 100 Hz joint states, ROS 1 and ROS 2.

Each bag is what :func:`demoskill.io.robot_recording.write_robot_recording` writes for a PR2
kinesthetic demonstration: ``sensor_msgs/JointState`` at 100 Hz with ``--joints`` joints in
one shuffled order (as a driver sends them; the row "ros1, shuffled" reshuffles them in every
message, the worst case), the gripper controller's state at 50 Hz and a world model of three
markers at 10 Hz, ``--seconds`` long. For each format the table gives, median of ``--repeats``:

- ``read``: ``load_demonstrations(folder, mapping=...)`` (the joints selected by name, the
  gripper aligned on the joint stamps, the scene by marker id and visibility);
- ``rosbags``: the floor, rosbags' own reader opening the same bags and deserialising every
  message of the three topics, nothing else (the ratio ``read / rosbags`` is demoskill's
  overhead);
- ``fk``: the PR2 left arm's forward kinematics of every row (``cartesian_from_joints``, the
  ``[robots]`` extra; skipped without it).

Run:  python benchmarks/bench_bag_read.py [--bags 24] [--seconds 30] [--repeats 3]

Timings are wall-clock on whatever else the machine is doing: treat them as rough.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

import demoskill
from _common import git_commit
from demoskill.io import load_demonstrations
from demoskill.io.robot_recording import robot_recording_mapping, write_robot_recording

ARM = (
    "l_shoulder_pan_joint",
    "l_shoulder_lift_joint",
    "l_upper_arm_roll_joint",
    "l_elbow_flex_joint",
    "l_forearm_roll_joint",
    "l_wrist_flex_joint",
    "l_wrist_roll_joint",
)


def write_bags(
    folder: Path, n_bags: int, seconds: float, n_joints: int, ros2: bool, shuffled: bool = False
) -> None:
    rng = np.random.default_rng(0)
    names = [*ARM, *(f"extra_joint_{k}" for k in range(n_joints - len(ARM)))]
    t = np.arange(round(seconds * 100)) / 100.0
    for i in range(n_bags):
        q = 0.3 * np.sin(np.outer(t, rng.uniform(0.1, 0.6, len(names))))
        q[:, :7] += [0.8, 0.4, 1.5, -1.2, 0.0, -1.0, 0.0]
        positions = np.tile(rng.uniform(-0.5, 0.5, (1, 3, 3)), (len(t), 1, 1))
        write_robot_recording(
            folder / (f"demo{i:02d}" if ros2 else f"demo{i:02d}.bag"),
            t,
            names,
            q,
            0.08 * (t > seconds / 2),
            object_ids=[0, 1, 2],
            object_positions=positions,
            ros2=ros2,
            shuffle_every_message=shuffled,
            seed=i,
        )


def read_raw(folder: Path) -> int:
    """rosbags alone: open each bag, deserialise every message; returns the count."""
    from rosbags.highlevel import AnyReader

    count = 0
    for path in sorted(p for p in folder.iterdir() if not p.name.startswith(".")):
        with AnyReader([path]) as reader:
            for connection, _, raw in reader.messages():
                reader.deserialize(raw, connection.msgtype)
                count += 1
    return count


def median_time(function, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), result


def robot_model():
    try:
        from demoskill.robot.model import RobotModel

        distribution = importlib.metadata.distribution("example-robot-data")
        urdf = distribution.locate_file(
            "cmeel.prefix/share/example-robot-data/robots/pr2_description/urdf/pr2.urdf"
        )
        return RobotModel(str(urdf), ee="l_gripper_tool_frame", base="torso_lift_link")
    except Exception as exc:  # the [robots] extra is optional
        print(f"(no FK column: {exc})")
        return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bags", type=int, default=24)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--joints", type=int, default=9, help="joints per JointState (>= 7)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_bag_read.json"))
    args = parser.parse_args()
    from demoskill.preprocess import cartesian_from_joints

    mapping = robot_recording_mapping({0: "a", 1: "b", 2: "c"}, ARM)
    robot = robot_model()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for fmt in ("ros1", "ros2", "ros1, shuffled"):
            folder = Path(tmp) / fmt
            folder.mkdir()
            ros2, shuffled = fmt == "ros2", fmt.endswith("shuffled")
            write_bags(folder, args.bags, args.seconds, args.joints, ros2, shuffled)
            size = sum(f.stat().st_size for f in folder.rglob("*") if f.is_file())
            read_raw(folder)  # warm-up: imports, type stores, file cache
            raw_s, messages = median_time(lambda f=folder: read_raw(f), args.repeats)
            read_s, demos = median_time(
                lambda f=folder: load_demonstrations(f, mapping=mapping), args.repeats
            )
            fk_s = float("nan")
            if robot is not None:
                fk_s, _ = median_time(
                    lambda d=demos: [cartesian_from_joints(x, robot, "gripper") for x in d],
                    args.repeats,
                )
            rows[fmt] = {
                "bags": args.bags,
                "messages": int(messages),
                "rows": int(sum(d.n_steps for d in demos)),
                "megabytes": size / 1e6,
                "read_s": read_s,
                "rosbags_s": raw_s,
                "fk_s": fk_s,
            }
    header = (
        f"{'format':15s} {'bags':>5s} {'messages':>9s} {'rows':>8s} {'MB':>6s} {'read s':>7s} "
        f"{'rosbags s':>9s} {'read/rosbags':>12s} {'fk s':>6s} {'µs/row read':>11s}"
    )
    print(
        f"{args.bags} bags x {args.seconds:g} s, 100 Hz joint states of {args.joints} joints, "
        f"median of {args.repeats}"
    )
    print(header)
    print("-" * len(header))
    for fmt, row in rows.items():
        print(
            f"{fmt:15s} {row['bags']:5d} {row['messages']:9d} {row['rows']:8d} "
            f"{row['megabytes']:6.1f} {row['read_s']:7.2f} {row['rosbags_s']:9.2f} "
            f"{row['read_s'] / row['rosbags_s']:12.2f} {row['fk_s']:6.2f} "
            f"{1e6 * row['read_s'] / row['rows']:11.1f}"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "commit": git_commit(),
                "python": platform.python_version(),
                "numpy": np.__version__,
                "demoskill": demoskill.__version__,
                "rosbags": importlib.metadata.version("rosbags"),
                "args": {k: str(v) for k, v in vars(args).items()},
                "rows": rows,
            },
            indent=2,
        )
    )
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
