"""Forward and inverse kinematics of RobotModel on real arms: accuracy and speed, and the
choice of pinocchio over MuJoCo for MJCF files.

Arms: the UR5 (``tool0``), the PR2's left arm (``l_gripper_tool_frame`` in
``torso_lift_link``) and the Panda (``panda_hand``) from example-robot-data's URDFs, and the
Panda MJCF of gymnasium-robotics (site ``end_effector``). For each arm, ``--poses`` random
joint vectors within the limits (continuous joints over three turns) give reachable poses;
IK from the home configuration (16 seeded restarts when the first solve does not reach the
pose) must reach each one. Reported: the share reached within 1 mm and 0.01 rad, the median
and largest position and angle errors of the reached poses, and the median time per solve.

FK speed on the same MJCF file and joint values: pinocchio's forward kinematics of the
end-effector frame against MuJoCo's ``mj_kinematics``, and the two with the Jacobian (one IK
iteration's model work), with the largest difference between their poses and Jacobians; and
``RobotModel.forward`` / ``pose_and_jacobian`` end to end (Python checks and conversions).

Run:  python benchmarks/bench_robot.py [--poses 300] [--seed 0]

Timings are wall-clock on whatever else the machine is doing: treat them as rough.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import importlib.metadata  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import demoskill  # noqa: E402
from _common import git_commit  # noqa: E402
from demoskill.robot.model import RobotModel  # noqa: E402

ROBOTS = Path("cmeel.prefix", "share", "example-robot-data", "robots")
ARMS = {
    "UR5 (URDF)": ("ur_description/urdf/ur5_robot.urdf", "tool0", None),
    "PR2 left arm (URDF)": (
        "pr2_description/urdf/pr2.urdf",
        "l_gripper_tool_frame",
        "torso_lift_link",
    ),
    "Panda (URDF)": ("panda_description/urdf/panda.urdf", "panda_hand", None),
}


def urdf(relative: str) -> Path:
    return Path(
        str(importlib.metadata.distribution("example-robot-data").locate_file(ROBOTS / relative))
    )


def panda_mjcf(folder: Path) -> Path:
    from demoskill.sim.assets import panda_asset_dir, panda_fragment

    assets = panda_asset_dir()
    fragment = panda_fragment("assets.xml").replace(
        'meshdir="franka_assets/meshes"', f'meshdir="{assets / "meshes"}"'
    )
    path = folder / "panda.xml"
    path.write_text(
        f'<mujoco model="panda">{fragment}<worldbody>{panda_fragment("chain.xml")}'
        "</worldbody></mujoco>"
    )
    return path


def random_q(robot: RobotModel, rng: np.random.Generator, n: int) -> np.ndarray:
    lower, upper = robot.joint_limits
    lower = np.where(np.isfinite(lower), lower, -3 * np.pi)
    upper = np.where(np.isfinite(upper), upper, 3 * np.pi)
    return rng.uniform(lower, upper, size=(n, robot.n_joints))


def ik_row(robot: RobotModel, poses: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    position_errors, angle_errors, times, reached = [], [], [], 0
    for q in random_q(robot, rng, poses):
        position, quaternion = robot.forward(q)
        start = time.perf_counter()
        result = robot.solve(position, quaternion)
        times.append(time.perf_counter() - start)
        p, r = robot.forward(result.q)
        error_p = float(np.linalg.norm(p - position))
        error_r = float(2 * np.arccos(min(1.0, abs(float(np.dot(r, quaternion))))))
        lower, upper = robot.joint_limits
        inside = bool(np.all(result.q >= lower - 1e-12) and np.all(result.q <= upper + 1e-12))
        if result.converged and error_p <= 1e-3 and error_r <= 1e-2 and inside:
            reached += 1
            position_errors.append(error_p)
            angle_errors.append(error_r)
    return {
        "poses": poses,
        "reached": reached / poses,
        "position_median_m": float(np.median(position_errors)),
        "position_max_m": float(np.max(position_errors)),
        "angle_median_rad": float(np.median(angle_errors)),
        "angle_max_rad": float(np.max(angle_errors)),
        "ik_ms_median": 1e3 * float(np.median(times)),
    }


def _per_call_us(function, rows: np.ndarray) -> float:
    start = time.perf_counter()
    for row in rows:
        function(row)
    return 1e6 * (time.perf_counter() - start) / len(rows)


def fk_speed(path: Path, robot: RobotModel, seed: int, calls: int = 2000) -> dict:
    """Per call: the libraries alone (pinocchio's FK of the end-effector frame against
    MuJoCo's mj_kinematics), FK + Jacobian (what each IK iteration needs), and
    RobotModel.forward end to end; with the largest difference of the poses."""
    import mujoco
    import pinocchio as pin

    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    site = model.site(robot.ee).id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    pin_model, pin_data, frame = robot._model, robot._data, robot._ee_frame
    q = random_q(robot, np.random.default_rng(seed), calls)

    def pin_fk(row):
        pin.forwardKinematics(pin_model, pin_data, row)
        pin.updateFramePlacement(pin_model, pin_data, frame)

    def pin_fk_jacobian(row):
        pin.computeFrameJacobian(pin_model, pin_data, row, frame, pin.LOCAL_WORLD_ALIGNED)
        pin.updateFramePlacement(pin_model, pin_data, frame)

    def mj_fk(row):
        data.qpos[:7] = row
        mujoco.mj_kinematics(model, data)

    def mj_fk_jacobian(row):
        mj_fk(row)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, jacr, site)

    out = {
        "pinocchio_fk_us": _per_call_us(pin_fk, q),
        "mujoco_fk_us": _per_call_us(mj_fk, q),
        "pinocchio_fk_jacobian_us": _per_call_us(pin_fk_jacobian, q),
        "mujoco_fk_jacobian_us": _per_call_us(mj_fk_jacobian, q),
        "robotmodel_forward_us": _per_call_us(robot.forward, q),
        "robotmodel_pose_and_jacobian_us": _per_call_us(robot.pose_and_jacobian, q),
    }
    difference = 0.0
    for row in q[:200]:
        mj_fk_jacobian(row)
        position, rotation, jacobian = robot.pose_and_jacobian(row)
        difference = max(
            difference,
            float(np.max(np.abs(position - data.site_xpos[site]))),
            float(np.max(np.abs(rotation - data.site_xmat[site].reshape(3, 3)))),
            float(np.max(np.abs(jacobian - np.vstack([jacp[:, :7], jacr[:, :7]])))),
        )
    out["max_difference"] = difference
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--poses", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/bench_robot.json"))
    args = parser.parse_args()
    rows = {}
    speed = None
    with tempfile.TemporaryDirectory() as tmp:
        arms = {name: RobotModel(urdf(f), ee=ee, base=base) for name, (f, ee, base) in ARMS.items()}
        mjcf = panda_mjcf(Path(tmp))
        arms["Panda (MJCF)"] = RobotModel(mjcf, ee="end_effector")
        for name, robot in arms.items():
            rows[name] = ik_row(robot, args.poses, args.seed)
        speed = fk_speed(mjcf, arms["Panda (MJCF)"], args.seed)
    header = (
        f"{'arm':22s} {'poses':>5s} {'reached':>8s} {'pos med':>9s} {'pos max':>9s} "
        f"{'ang med':>9s} {'ang max':>9s} {'IK ms':>7s}"
    )
    print(f"IK from home, 16 restarts; errors of the reached poses; seed {args.seed}")
    print(header)
    print("-" * len(header))
    for name, row in rows.items():
        print(
            f"{name:22s} {row['poses']:5d} {100 * row['reached']:7.1f}% "
            f"{row['position_median_m']:9.2e} {row['position_max_m']:9.2e} "
            f"{row['angle_median_rad']:9.2e} {row['angle_max_rad']:9.2e} {row['ik_ms_median']:7.2f}"
        )
    print("Panda MJCF, µs per call (same file, same joint values):")
    for what, pin_key, mj_key in (
        ("FK of the end effector", "pinocchio_fk_us", "mujoco_fk_us"),
        ("FK + Jacobian (one IK iteration)", "pinocchio_fk_jacobian_us", "mujoco_fk_jacobian_us"),
    ):
        print(
            f"  {what:34s} pinocchio {speed[pin_key]:7.1f}  MuJoCo {speed[mj_key]:7.1f}  "
            f"MuJoCo / pinocchio {speed[mj_key] / speed[pin_key]:5.2f}"
        )
    print(
        f"  RobotModel (checks, quaternion, base frame): forward "
        f"{speed['robotmodel_forward_us']:.1f}, pose_and_jacobian "
        f"{speed['robotmodel_pose_and_jacobian_us']:.1f}; largest difference to MuJoCo of "
        f"position, rotation and Jacobian entries {speed['max_difference']:.1e}"
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(
        json.dumps(
            {
                "commit": git_commit(),
                "python": platform.python_version(),
                "numpy": np.__version__,
                "demoskill": demoskill.__version__,
                "pinocchio": importlib.metadata.version("pin"),
                "args": {k: str(v) for k, v in vars(args).items()},
                "rows": rows,
                "fk_speed": speed,
            },
            indent=2,
        )
    )
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
