"""One trial of Experiment 1: replay the learned task in a scene, execute it with physics.

:func:`run_trial` goes through the pipeline of the paper's section IV-D for one scene: task
replay (:func:`demoskill.replay.replay`), inverse kinematics and splines
(:func:`demoskill.robot.trajectory.plan_to_joint_trajectory`), execution with physics and the
success check (:func:`demoskill.sim.pickplace.execute`). :func:`run_trials` runs many scenes in
worker processes; every trial is deterministic, so the results do not depend on their number.
The learned task travels to the workers as plain data (arrays and JSON-like dictionaries), so
any multiprocessing start method works.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from demoskill.demo import Demonstration, Scene
from demoskill.exceptions import DemoskillError
from demoskill.frames import FrameAssignment
from demoskill.segment.result import Segmentation

#: Rate of the joint commands sent to the simulator, Hz.
CONTROL_RATE = 100.0

_WORKER_TASK: dict[str, Any] = {}


def _task_payload(
    demos: Sequence[Demonstration], segmentation: Segmentation, frames: FrameAssignment
) -> dict[str, Any]:
    """The learned task as plain data (picklable for worker processes of any start method)."""
    return {
        "demos": [
            {
                "times": d.times,
                "values": d.values,
                "channels": d.channels,
                "scene": d.scene.to_dict(),
                "name": d.name,
            }
            for d in demos
        ],
        "segmentation": segmentation.to_dict(),
        "frames": frames.to_dict(),
    }


def _task_from_payload(
    payload: Mapping[str, Any],
) -> tuple[list[Demonstration], Segmentation, FrameAssignment]:
    demos = [
        Demonstration(
            times=d["times"],
            values=d["values"],
            channels=tuple(d["channels"]),
            scene=Scene.from_dict(d["scene"]),
            name=d["name"],
        )
        for d in payload["demos"]
    ]
    return (
        demos,
        Segmentation.from_dict(payload["segmentation"]),
        FrameAssignment.from_dict(payload["frames"]),
    )


def _init_worker(payload: Mapping[str, Any]) -> None:
    _WORKER_TASK.clear()
    _WORKER_TASK["task"] = _task_from_payload(payload)


def _simulator_state(execution: Any, index: Any, nq: int, k: int) -> np.ndarray:
    """Full ``qpos`` (nq,) of the run at sample ``k``, for rendering (fingers split evenly)."""
    from demoskill.rotations import quaternion_wxyz_from_xyzw

    qpos = np.zeros(nq)
    qpos[index.arm_qpos] = execution.joints[k]
    qpos[index.finger_qpos] = execution.finger_width[k] / 2.0
    for name, adr in index.block_qpos.items():
        qpos[adr : adr + 3] = execution.object_positions[name][k]
        qpos[adr + 3 : adr + 7] = quaternion_wxyz_from_xyzw(execution.object_quaternions[name][k])
    return qpos


def run_trial(
    task: tuple[list[Demonstration], Segmentation, FrameAssignment],
    config: Any,
    keep_states: bool = False,
) -> dict[str, Any]:
    """Replay the learned task in the scene of ``config`` with physics and check success.

    Parameters
    ----------
    task : (demos, segmentation, frames)
    config : demoskill.sim.pickplace.PickPlaceConfig
    keep_states : bool
        Also return ``"states"``: the simulator ``qpos`` at the start and at the end of every
        executed segment (the last one after the hold time), for Figure 4.

    Returns
    -------
    dict
        ``scene``, ``red``, ``green``, ``success``, ``reason`` (``"ok"`` or the stage and what
        went wrong), ``demo_used``, ``frames`` and ``skills`` of the replayed segments,
        ``offset_m`` (red minus green centre at the end), per-stage seconds.
    """
    from demoskill.replay import replay
    from demoskill.robot.panda import PandaKinematics
    from demoskill.robot.trajectory import plan_to_joint_trajectory
    from demoskill.sim.pickplace import execute
    from demoskill.sim.scene import build_model, model_index

    demos, segmentation, frames = task
    record: dict[str, Any] = {
        "scene": config.name,
        "red": list(config.red),
        "green": list(config.green),
        "success": False,
    }
    stage = "replay"
    began = time.perf_counter()
    try:
        plan = replay(demos, segmentation, frames, config.scene())
        record.update(
            demo_used=plan.demo_name, frames=list(plan.frames), skills=list(plan.segment_skills)
        )
        record["replay_s"] = round(time.perf_counter() - began, 3)
        stage, began = "inverse kinematics", time.perf_counter()
        trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=CONTROL_RATE)
        record["ik_s"] = round(time.perf_counter() - began, 3)
        stage, began = "execution", time.perf_counter()
        execution = execute(trajectory, config)
        record["execute_s"] = round(time.perf_counter() - began, 3)
    except DemoskillError as exc:
        record["reason"] = f"{stage} failed: {exc}"
        return record
    record["success"] = bool(execution.success)
    record["reason"] = execution.check.reason
    record["offset_m"] = [round(float(v), 4) for v in execution.check.offset]
    record["plan_duration_s"] = round(float(plan.times[-1] - plan.times[0]), 3)
    if keep_states:
        model, index = build_model(), model_index()
        samples = [0]
        for k in range(plan.n_segments):
            t = plan.times[plan.segment_end(k)] - plan.times[0]
            samples.append(int(np.argmin(np.abs(execution.times - t))))
        samples[-1] = len(execution.times) - 1
        record["states"] = [_simulator_state(execution, index, model.nq, k) for k in samples]
    return record


#: Modules the fork server imports once, so that each worker starts without importing them.
_PRELOAD = ["demoskill.experiments.pickplace_trials", "demoskill.sim.pickplace"]


def worker_pool(jobs: int, **kwargs: Any) -> concurrent.futures.ProcessPoolExecutor:
    """A pool of ``jobs`` worker processes forked from a clean fork server.

    The workers inherit no threads and no OpenGL/EGL context from the calling process (forking
    a process that has rendered can break the child's renderer), and they start quickly because
    the server has imported the simulator once (:data:`_PRELOAD`). Where there is no fork
    server (Windows), fresh "spawn" processes are used.
    """
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(_PRELOAD)
    else:  # pragma: no cover - Windows
        context = multiprocessing.get_context("spawn")
    return concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=context, **kwargs)


def _trial_in_worker(config: Any) -> dict[str, Any]:
    """One trial; fixed novel scenes (names starting with ``novel``) also get their Figure 4
    images (``"images"``), rendered here so that rendering runs in parallel too.

    The warnings a trial raises (e.g. a DMP that stopped at its time cap) are kept in the
    record's ``"warnings"`` rather than printed, so that 100 scenes stay readable.
    """
    figure = config.name.startswith("novel")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        record = run_trial(_WORKER_TASK["task"], config, keep_states=figure)
    record["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    if "states" in record:
        from demoskill.sim.scene import build_model
        from demoskill.viz.scene import render_states

        record["images"] = render_states(build_model(), record.pop("states"))
    return record


def run_trials(
    demos: Sequence[Demonstration],
    segmentation: Segmentation,
    frames: FrameAssignment,
    configs: Sequence[Any],
    jobs: int = 1,
    on_done: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """:func:`run_trial` for every configuration, in ``jobs`` processes, results in order.

    Fixed novel scenes (names starting with ``novel``) come with their Figure 4 images.
    """
    payload = _task_payload(demos, segmentation, frames)
    if jobs <= 1 or len(configs) <= 1:
        _init_worker(payload)
        results = []
        for config in configs:
            results.append(_trial_in_worker(config))
            if on_done:
                on_done(results[-1])
        return results
    with worker_pool(
        min(jobs, len(configs)), initializer=_init_worker, initargs=(payload,)
    ) as pool:
        results = []
        for result in pool.map(_trial_in_worker, configs, chunksize=1):
            results.append(result)
            if on_done:
                on_done(result)
    return results
