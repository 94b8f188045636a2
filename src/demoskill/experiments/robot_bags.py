"""A real robot's path end to end, without a robot: bags of joint states in, a bag of joint
commands out, executed with physics.

The simulated Panda is recorded as a real robot is (issue 18, "How to test it without a real
robot"), and the pipeline is run only through the commands a user types:

1. *Record.* The scripted demonstrator of :class:`demoskill.sim.pickplace.PickPlace` in its 5
   demonstration configurations, with physics (:meth:`~demoskill.sim.task.SimTask.
   record_demonstration`). Each run is written as ROS 1 bags and as ROS 2 bags
   (:func:`demoskill.io.robot_recording.write_robot_recording`), split into consecutive parts:
   ``sensor_msgs/JointState`` at 100 Hz with all 9 joints (7 arm joints and 2 finger slides,
   measured) in an order shuffled message by message; the gripper controller's state at
   50 Hz (``set_point``: the command, 0 open, 1 closed; ``process_value``: the measured
   closure); a world model at 10 Hz of AR markers (integer id, visibility flag,
   ``PoseStamped``), where a marker under the hand is hidden (``visible`` false, a zero pose,
   as a tracker that lost it reports) and the green marker is missing from the first messages.
   Beside them: the robot's model file (:func:`write_panda_model`: the simulator's own MJCF
   with its meshes and a ``home`` keyframe), the mapping YAML and, for ROS 2, the ``.msg``
   definitions of the custom types.
2. *Learn and replay* with :func:`demoskill.cli.main`, exactly as a user would, in
   ``DIR/ros1`` (and ``DIR/ros2``)::

       demoskill learn parts/ --mapping mapping.yaml --join --robot ../robot/panda.xml \\
           --ee end_effector --library library [--chains C --iters I] --jobs J
       demoskill replay --library library --scene ../scenes/random1.json \\
           --robot ../robot/panda.xml --ee end_effector --out plans/random1.bag

   (a ROS 2 input gets a ROS 2 plan: ``--out plans/random1``, a bag folder).
3. *Execute.* Each plan bag is read back (:func:`demoskill.io.load_joint_trajectory`) and its
   joint commands run with physics (:meth:`~demoskill.sim.task.SimTask.execute`) in its scene;
   success is the task's own check (the red block rests on the green one).

Why the MJCF and not a URDF: the Panda URDF of ``example-robot-data`` is not the simulated
arm's kinematics at the same joint values (its joint zeros differ from the gymnasium-robotics
model's; the transform between its ``panda_hand`` and the simulator's end-effector site varies
with the joints), so bags of the simulator's joint angles read through it would give wrong
poses. A robot is read through its own model file, here the simulator's.

Run ``python -m demoskill.experiments.robot_bags --out DIR``; ``DIR/results.json``,
``DIR/report.md`` and ``DIR/commands.sh`` (the commands, to paste) are written.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import shutil
import sys
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import write_bytes_atomic, write_text_atomic
from demoskill._random import spawn_seeds
from demoskill.exceptions import DemoskillError, SimulationError
from demoskill.experiments.runner import check_choice, check_settings, parallel_map
from demoskill.limits import worker_count

#: The model file written beside the bags and its end-effector site.
ROBOT_FILE = "panda.xml"
EE = "end_effector"
#: The bag formats: name -> ROS 2 or not.
FORMATS: dict[str, bool] = {"ros1": False, "ros2": True}
#: AR marker id of each perceived object (not their order in the task: read by id).
MARKER_IDS: dict[str, int] = {"red_block": 4, "green_block": 9}
#: A marker is hidden while the end effector is within this horizontal distance of it and
#: above it (the hand between the overhead camera and the marker), metres.
OCCLUSION_RADIUS = 0.06
#: The green marker is missing from the world model for this long at the start (s): the scene
#: is the first *visible* pose of each marker.
LATE_MARKER_S = 0.3
#: Seconds between the parts of a recording: about one sample period, as ``rosbag record
#: --split`` leaves them (one or two 10 ms samples are not recorded between two parts).
PART_GAP = 0.01
#: The object poses' frame (the model's root: the MJCF's world is the robot base).
FRAME_ID = "world"


# -- the robot's model file -------------------------------------------------------------------
def write_panda_model(folder: str | os.PathLike[str]) -> Path:
    """Write the simulated Panda's MJCF, ``folder/panda.xml``, with its meshes (under
    ``folder/franka_assets/meshes``) and a ``home`` keyframe (the arm at
    :data:`~demoskill.robot.panda_model.HOME_Q`, the fingers open): what a robot's model
    package holds. Returns the file's path."""
    from demoskill.robot.panda_model import FINGER_OPEN, HOME_Q, panda_mesh_assets, panda_xml

    folder = Path(folder)
    for name, data in panda_mesh_assets().items():
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(target, data)
    home = " ".join(f"{v:g}" for v in [*HOME_Q, FINGER_OPEN, FINGER_OPEN])
    xml = panda_xml().replace(
        "</mujoco>", f'<keyframe><key name="home" qpos="{home}"/></keyframe></mujoco>'
    )
    path = folder / ROBOT_FILE
    write_text_atomic(path, xml)
    return path


# -- a recording as the robot writes it -------------------------------------------------------
def recording_arrays(task: Any, recording: Any) -> dict[str, Any]:
    """The arrays of :func:`~demoskill.io.robot_recording.write_robot_recording` for one
    simulated run (the command period, as :meth:`~demoskill.sim.task.SimTask.demonstration`
    keeps): measured joints, gripper command and closure, marker poses and visibility."""
    from demoskill.robot.panda import PandaKinematics
    from demoskill.robot.panda_model import ARM_JOINTS, FINGER_JOINTS, FINGER_OPEN

    run = recording.run
    keep = run.times <= run.commands_end + 1e-9
    times = run.times[keep]
    index = task.robot_index()
    joints = np.column_stack([run.joints[keep], run.qpos[keep][:, index.finger_qpos]])
    names = [n for n in task.perceived if n in MARKER_IDS]
    if names != list(task.perceived):
        raise SimulationError(
            f"robot bags need a marker id for each perceived object of {task.name}; "
            f"have {', '.join(MARKER_IDS)}"
        )
    positions = np.stack([run.object_positions[n][keep] for n in names], axis=1)
    orientations = np.stack([run.object_quaternions[n][keep] for n in names], axis=1)
    hand, _ = PandaKinematics().forward_many(run.joints[keep])
    offset = positions - hand[:, None, :]
    hidden = (np.linalg.norm(offset[..., :2], axis=2) < OCCLUSION_RADIUS) & (offset[..., 2] < 0)
    positions = np.where(hidden[..., None], 0.0, positions)
    orientations = np.where(hidden[..., None], [0.0, 0.0, 0.0, 1.0], orientations)
    present = np.ones_like(hidden)
    present[times < LATE_MARKER_S, names.index("green_block")] = False
    width = run.finger_width[keep]
    return {
        "times": times - times[0],
        "joint_names": [*ARM_JOINTS, *FINGER_JOINTS],
        "joint_positions": joints,
        "gripper": np.clip(1.0 - width / (2 * FINGER_OPEN), 0.0, 1.0),
        "gripper_set_point": run.gripper[keep],
        "object_ids": [MARKER_IDS[n] for n in names],
        "object_positions": positions,
        "object_orientations": orientations,
        "object_visible": ~hidden,
        "object_present": present,
    }


def write_recording_bags(
    arrays: Mapping[str, Any],
    path: str | os.PathLike[str],
    ros2: bool,
    parts: int = 3,
    seed: Any = 0,
) -> list[Path]:
    """:func:`~demoskill.io.robot_recording.write_robot_recording` of :func:`recording_arrays`,
    split into ``parts`` consecutive bags; returns their paths."""
    from demoskill.io.robot_recording import write_robot_recording

    arrays = dict(arrays)
    return write_robot_recording(
        path,
        arrays.pop("times"),
        arrays.pop("joint_names"),
        arrays.pop("joint_positions"),
        arrays.pop("gripper"),
        **arrays,
        ros2=ros2,
        parts=parts,
        part_gap=PART_GAP,
        frame_id=FRAME_ID,
        seed=seed,
    )


def write_mapping(folder: str | os.PathLike[str], ros2: bool) -> Path:
    """``folder/mapping.yaml``: the gripper command (``set_point``), the joint states by name,
    the scene from the world model by marker id and visibility; for ROS 2 the custom message
    definitions (``folder/msg/...``). Returns the mapping's path."""
    from demoskill.io.robot_recording import MESSAGE_DEFINITIONS, robot_recording_mapping

    folder = Path(folder)
    ids = {v: k for k, v in MARKER_IDS.items()}
    mapping = robot_recording_mapping(ids, gripper_field="set_point")
    if ros2:
        files = []
        for kind, text in MESSAGE_DEFINITIONS.items():
            package, _, name = kind.split("/")
            relative = Path("msg", package, "msg", f"{name}.msg")
            (folder / relative).parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(folder / relative, text)
            files.append(relative.as_posix())
        mapping["msg_files"] = files
    path = folder / "mapping.yaml"
    write_text_atomic(path, _yaml_text(mapping))
    return path


def _yaml_text(data: Any) -> str:
    """``data`` as block-style YAML (ruamel.yaml, the reader's library)."""
    from ruamel.yaml import YAML

    yaml = YAML(typ="safe", pure=True)
    yaml.default_flow_style = False
    text = io.StringIO()
    yaml.dump(data, text)
    return text.getvalue()


# -- the user's commands ----------------------------------------------------------------------
def learn_command(
    parts: str, mapping: str, robot: str, library: str, extra: Sequence[str] = ()
) -> list[str]:
    """``demoskill learn`` arguments (without the program name)."""
    return [
        "learn",
        parts,
        "--mapping",
        mapping,
        "--join",
        "--robot",
        robot,
        "--ee",
        EE,
        "--library",
        library,
        *extra,
    ]


def replay_command(library: str, scene: str, robot: str, out: str) -> list[str]:
    """``demoskill replay`` arguments (without the program name)."""
    return [
        "replay",
        "--library",
        library,
        "--scene",
        scene,
        "--robot",
        robot,
        "--ee",
        EE,
        "--out",
        out,
    ]


def run_cli(argv: Sequence[str], cwd: Path) -> tuple[int, str, str]:
    """:func:`demoskill.cli.main` on ``argv`` in the folder ``cwd`` (relative paths, as a user
    types them); returns the exit code and what it printed on stdout and stderr."""
    from demoskill.cli import main

    out, err = io.StringIO(), io.StringIO()
    before = Path.cwd()
    os.chdir(cwd)
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            warnings.catch_warnings(record=True) as caught,
        ):
            warnings.simplefilter("always")  # printed as a user sees them, never raised
            code = main(list(argv))
    finally:
        os.chdir(before)
    printed = "".join(f"{w.category.__name__}: {w.message}\n" for w in caught)
    return code, out.getvalue(), err.getvalue() + printed


def shell_line(argv: Sequence[str]) -> str:
    """The command as a user pastes it."""
    import shlex

    return "demoskill " + " ".join(shlex.quote(a) for a in argv)


# -- executing a plan bag ---------------------------------------------------------------------
def trajectory_for_sim(trajectory: Any) -> Any:
    """The bag's joint trajectory with its columns in the simulator's arm joint order (by
    name), the gripper command as it is."""
    from demoskill.robot.panda_model import ARM_JOINTS
    from demoskill.robot.trajectory import JointTrajectory

    names = list(trajectory.joint_names)
    missing = [n for n in ARM_JOINTS if n not in names]
    if missing:
        raise SimulationError(
            f"the joint trajectory lacks the arm joint(s) {', '.join(missing)} "
            f"(it has {', '.join(names)})"
        )
    columns = [names.index(n) for n in ARM_JOINTS]
    return JointTrajectory(
        times=trajectory.times,
        positions=trajectory.positions[:, columns],
        gripper=trajectory.gripper,
        velocities=trajectory.velocities[:, columns],
        joint_names=ARM_JOINTS,
    )


_WORKER: dict[str, Any] = {}


def _set_worker(state: Mapping[str, Any]) -> None:
    _WORKER.clear()
    _WORKER.update(state)


def _scene_trial(job: tuple[str, Any]) -> dict[str, Any]:
    """Replay one scene by the CLI (``demoskill replay ... --out plan``), read the plan bag
    and execute it with physics; the trial's record."""
    from demoskill.io.joint_trajectory import load_joint_trajectory

    fmt, config = job
    task, root = _WORKER["task"], Path(_WORKER["root"])
    plan = _plan_path(config.name, FORMATS[fmt])
    scene, robot = f"../scenes/{config.name}.json", f"../robot/{ROBOT_FILE}"
    argv = replay_command("library", scene, robot, plan)
    record: dict[str, Any] = {"format": fmt, "scene": config.name, "config": config.to_dict()}
    began = time.perf_counter()
    code, out, err = run_cli(argv, root / fmt)
    record.update(replay_s=round(time.perf_counter() - began, 3), replay_exit=code)
    if code != 0:
        return record | {"success": False, "reason": f"replay failed: {err.strip()}"}
    record["replayed"] = out.splitlines()[0] if out else ""
    began = time.perf_counter()
    try:
        trajectory = trajectory_for_sim(load_joint_trajectory(root / fmt / plan))
        run = task.execute(trajectory, config)
    except DemoskillError as exc:
        return record | {"success": False, "reason": f"execution failed: {exc}"}
    record.update(execute_s=round(time.perf_counter() - began, 3), commands=trajectory.n_steps)
    return record | {"success": bool(run.success), "reason": run.check.reason}


# -- the experiment ---------------------------------------------------------------------------
def _record_one(config: Any) -> Any:
    return _WORKER["task"].record_demonstration(config)


def _plan_path(scene: str, ros2: bool) -> str:
    """Where ``demoskill replay --out`` writes a scene's plan: a ROS 2 plan for a ROS 2 input."""
    return f"plans/{scene}" + ("" if ros2 else ".bag")


def _write_format(
    task: Any, recordings: Sequence[Any], folder: Path, ros2: bool, parts: int, seed: Any
) -> list[Path]:
    """The bags of every recording and the mapping in ``folder`` (its old outputs removed)."""
    for sub in ("parts", "library", "plans"):
        shutil.rmtree(folder / sub, ignore_errors=True)  # this run's own outputs
    (folder / "parts").mkdir(parents=True)
    (folder / "plans").mkdir()
    seeds = spawn_seeds(seed, len(recordings))
    bags = []
    for recording, bag_seed in zip(recordings, seeds, strict=True):
        name = recording.config.name + ("" if ros2 else ".bag")
        arrays = recording_arrays(task, recording)
        bags += write_recording_bags(arrays, folder / "parts" / name, ros2, parts, bag_seed)
    write_mapping(folder, ros2)
    return bags


def _run_format(
    fmt: str, state: dict, recordings: Sequence[Any], configs: Sequence[Any], options: dict
) -> dict[str, Any]:
    """Bags, ``demoskill learn``, and every scene's replay and execution for one format."""
    task, folder, ros2 = state["task"], Path(state["root"]) / fmt, FORMATS[fmt]
    began = time.perf_counter()
    bags = _write_format(task, recordings, folder, ros2, options["parts"], options["bag_seed"])
    written = time.perf_counter()
    options["say"](f"{fmt}: {len(bags)} bags written; learning")
    robot = f"../robot/{ROBOT_FILE}"
    learn = learn_command("parts/", "mapping.yaml", robot, "library", options["learn_options"])
    code, out, err = run_cli(learn, folder)
    if code != 0:
        raise SimulationError(f"{shell_line(learn)} failed in {folder}: {err.strip()}")
    learned = time.perf_counter()
    options["say"](f"{fmt}: learned; replaying and executing {len(configs)} scenes")
    jobs = [(fmt, c) for c in configs]
    trials = parallel_map(_scene_trial, jobs, options["jobs"], _set_worker, (state,))
    done = time.perf_counter()
    first = configs[0].name
    replay = replay_command("library", f"../scenes/{first}.json", robot, _plan_path(first, ros2))
    successes = int(sum(t["success"] for t in trials))
    options["say"](f"{fmt}: {successes}/{len(trials)} scenes: red block on the green one")
    return {
        "bags": [p.relative_to(folder).as_posix() for p in bags],
        "commands": {"learn": shell_line(learn), "replay": shell_line(replay)},
        "learn_output": out,
        "successes": successes,
        "trials": len(trials),
        "failures": [t for t in trials if not t["success"]],
        "timings_s": {
            "write_bags": round(written - began, 2),
            "learn": round(learned - written, 2),
            "replay_and_execute": round(done - learned, 2),
        },
        "records": trials,
    }


def run_robot_bags(
    out_dir: str | os.PathLike[str],
    scenes: int = 100,
    seed: int = 0,
    formats: Sequence[str] = tuple(FORMATS),
    parts: int = 3,
    chains: int | None = None,
    iters: int | None = None,
    jobs: int | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Record, learn and replay through the CLI, execute (see the module docstring).

    Parameters
    ----------
    out_dir : path
        Receives ``robot/`` (the model), ``scenes/`` (the new scenes, JSON), per format
        ``<fmt>/parts/`` (the bags), ``<fmt>/mapping.yaml``, ``<fmt>/library/``,
        ``<fmt>/plans/``; ``results.json``, ``report.md``, ``commands.sh``.
    scenes : int
        Random novel scenes (:meth:`~demoskill.sim.pickplace.PickPlace.random_configurations`).
    seed : int
        Seeds the bags' shuffling and the scenes (independent streams); the learning uses the
        CLI's default seed.
    formats : sequence of "ros1", "ros2"
    parts : int
        Bags per demonstration.
    chains, iters : int, optional
        Passed to ``demoskill learn`` as ``--chains`` / ``--iters`` when given (the CLI's
        defaults otherwise: 10 x 1000).
    jobs : int, optional
        Worker processes (default all CPUs, :func:`demoskill.limits.worker_count`); passed
        to ``learn`` as ``--jobs`` too.
        Results do not depend on it.
    progress : bool
        Stage lines on standard error.

    Returns
    -------
    dict
        The content of ``results.json``: ``settings``, ``robot``, and per format the bags,
        the commands, ``successes`` of ``trials``, the failures, timings and every record.
    """
    from demoskill.sim.pickplace import PickPlace

    check_settings(scenes=(scenes, 1), parts=(parts, 1))
    if jobs is not None:
        check_settings(jobs=(jobs, 1))
    jobs = worker_count(jobs)
    for fmt in formats:
        check_choice("format", fmt, tuple(FORMATS))
    sampler = {k: v for k, v in (("chains", chains), ("iters", iters)) if v is not None}
    check_settings(**{k: (v, 1) for k, v in sampler.items()})
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()

    def say(text: str) -> None:
        if progress:
            print(f"[robot-bags {time.perf_counter() - started:6.0f} s] {text}", file=sys.stderr)

    task = PickPlace()
    bag_seed, scene_seed = spawn_seeds(seed, 2)
    demo_configs = task.demonstration_configurations()
    say(f"recording {len(demo_configs)} demonstrations with physics")
    state = {"task": task, "root": str(root)}
    recordings = parallel_map(_record_one, demo_configs, jobs, _set_worker, (state,))
    write_panda_model(root / "robot")
    recorded = time.perf_counter()
    configs = task.random_configurations(scenes, scene_seed)
    (root / "scenes").mkdir(exist_ok=True)
    for config in configs:
        task.scene(config).save(root / "scenes" / f"{config.name}.json")
    task.save_configurations(configs, root / "scenes" / "configurations.json")
    learn_options = [a for k, v in sampler.items() for a in (f"--{k}", str(v))]
    options = {"parts": parts, "bag_seed": bag_seed, "jobs": jobs, "say": say,
               "learn_options": [*learn_options, "--jobs", str(jobs)]}  # fmt: skip
    settings = {"scenes": scenes, "seed": seed, "formats": list(formats), "parts": parts,
                "chains": chains, "iters": iters, "jobs": jobs}  # fmt: skip
    results: dict[str, Any] = {
        "experiment": "robot-bags",
        "settings": settings,
        "robot": {"file": f"robot/{ROBOT_FILE}", "ee": EE, "marker_ids": MARKER_IDS},
        "formats": {fmt: _run_format(fmt, state, recordings, configs, options) for fmt in formats},
        "timings_s": {"record": round(recorded - started, 2)},
        "wall_time_s": round(time.perf_counter() - started, 2),
        "machine": {"cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
    }
    write_text_atomic(root / "results.json", json.dumps(results, indent=1, default=str) + "\n")
    write_text_atomic(root / "commands.sh", commands_text(results))
    write_text_atomic(root / "report.md", report_text(results))
    return results


def commands_text(results: Mapping[str, Any]) -> str:
    """The user's commands of every format, to paste (run in ``DIR/<format>``)."""
    lines = ["#!/bin/sh", "# run in DIR/ros1 or DIR/ros2 (paths are relative to it)", "set -e"]
    for fmt, r in results["formats"].items():
        lines += [f"# {fmt}", f"cd {fmt}", r["commands"]["learn"], r["commands"]["replay"], "cd .."]
    return "\n".join(lines) + "\n"


def report_text(results: Mapping[str, Any]) -> str:
    """``report.md``: the commands, the success counts, the failures, the timings."""
    s = results["settings"]
    lines = [
        "# Robot bags end to end: ROS bags of joint states -> a joint trajectory bag -> physics",
        "",
        f"PickPlace, 5 scripted demonstrations recorded as bags ({s['parts']} parts each), "
        f"learned and replayed through `demoskill.cli.main`, executed in {s['scenes']} random "
        f"scenes (seed {s['seed']}).",
        "",
        "| input | red on green | write bags (s) | learn (s) | replay + execute (s) |",
        "|---|---|---|---|---|",
    ]
    for fmt, r in results["formats"].items():
        t = r["timings_s"]
        lines.append(
            f"| {fmt} | {r['successes']}/{r['trials']} | {t['write_bags']} | "
            f"{t['learn']} | {t['replay_and_execute']} |"
        )
    for fmt, r in results["formats"].items():
        lines += [
            "",
            f"## {fmt}",
            "",
            "```sh",
            r["commands"]["learn"],
            r["commands"]["replay"],
            "```",
            "",
        ]
        lines += [f"- {f['scene']}: {f['reason']}" for f in r["failures"]] or ["No failures."]
    machine = results["machine"]
    lines += [
        "",
        f"Wall time {results['wall_time_s']:.0f} s on {machine['cpus']} CPUs shared with other "
        f"jobs (load average {machine['load_average'][0]:.1f}).",
    ]
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m demoskill.experiments.robot_bags --out DIR [...]``."""
    parser = argparse.ArgumentParser(
        prog="python -m demoskill.experiments.robot_bags",
        description="Record the simulated Panda as ROS 1 and ROS 2 bags, learn and replay "
        "through the demoskill CLI, execute the plan bags with physics.",
    )
    parser.add_argument("--out", required=True, metavar="DIR")
    parser.add_argument("--scenes", type=int, default=100, help="random novel scenes (100)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--formats", nargs="+", choices=tuple(FORMATS), default=list(FORMATS))
    parser.add_argument("--parts", type=int, default=3, help="bags per demonstration (3)")
    parser.add_argument("--chains", type=int, default=None, help="demoskill learn --chains")
    parser.add_argument("--iters", type=int, default=None, help="demoskill learn --iters")
    parser.add_argument("--jobs", type=int, default=None)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    try:
        results = run_robot_bags(
            args.out,
            args.scenes,
            args.seed,
            args.formats,
            args.parts,
            args.chains,
            args.iters,
            args.jobs,
            not args.quiet,
        )
    except DemoskillError as exc:
        print(f"robot-bags: error: {exc}", file=sys.stderr)
        return 2
    for fmt, r in results["formats"].items():
        print(f"{fmt}: {r['successes']}/{r['trials']} scenes")
    print(f"{results['wall_time_s']:.0f} s; report: {Path(args.out) / 'report.md'}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
