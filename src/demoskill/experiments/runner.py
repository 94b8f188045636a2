"""What every experiment runs the same way: worker processes, demonstrations, replay trials,
settings checks and the run's bookkeeping.

- :func:`worker_context` / :func:`parallel_map`: worker processes forked from a clean fork server
  (no threads or OpenGL context inherited, so rendering works in them), results in input order;
  every job is deterministic, so results do not depend on the number of workers.
- :func:`demonstrate`: the scripted demonstrator's raw recordings (and optionally the frames of
  a video of each).
- :func:`run_trials`: replay a learned task in many scenes with physics (:func:`run_trial`:
  ``task.plan(scene)``, inverse kinematics, execution, the task's success check), with Figure 4
  images and a video for the scenes asked.
- :func:`check_settings`, :class:`ExperimentRun`: one check of the numeric settings, and the
  output folder, stage timer, ``results.json`` and run information of one experiment.
- :func:`make_segmenter`: the segmenter settings an experiment learns with (``--segmenter``).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from demoskill import __version__
from demoskill._atomic import write_text_atomic
from demoskill._json import jsonable
from demoskill._parallel import executor
from demoskill.exceptions import DemoskillError, SimulationError
from demoskill.experiments.report import StageTimer, load_average

#: Modules the fork server imports once, so that each worker starts without importing them.
PRELOAD = ["demoskill.experiments.runner", "demoskill.sim.task", "demoskill.robot.panda"]
#: Videos: frames per second, and how much faster than real time the demonstrations play.
VIDEO_FPS = 5.0
DEMO_VIDEO_SPEED = 2.0
#: Frame size of the videos (MP4 needs multiples of 16).
VIDEO_SIZE = (320, 240)

_WORKER: dict[str, Any] = {}


# -- processes --------------------------------------------------------------------------------
def worker_context() -> Any:
    """The start method of the experiments' worker processes: forked from a clean fork server.

    The workers inherit no threads and no OpenGL/EGL context from the calling process (forking
    a process that has rendered can break the child's renderer), and they start quickly because
    the server has imported the simulator once (:data:`PRELOAD`). Where there is no fork server
    (Windows), fresh "spawn" processes are used.
    """
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        return context
    return multiprocessing.get_context("spawn")  # pragma: no cover - Windows


def parallel_map(
    fn: Callable[[Any], Any],
    items: Sequence[Any],
    jobs: int,
    initializer: Callable[..., None] | None = None,
    initargs: tuple[Any, ...] = (),
    on_done: Callable[[Any], None] | None = None,
) -> list[Any]:
    """``[fn(item) for item in items]`` in ``jobs`` worker processes (in this one for 1)."""
    if jobs <= 1 or len(items) <= 1:
        if initializer is not None:
            initializer(*initargs)
        results = []
        for item in items:
            results.append(fn(item))
            if on_done:
                on_done(results[-1])
        return results
    workers = min(jobs, len(items))
    with executor(workers, initializer=initializer, initargs=initargs,
                  mp_context=worker_context()) as pool:  # fmt: skip
        results = []
        for result in pool.map(fn, items, chunksize=1):
            results.append(result)
            if on_done:
                on_done(result)
    return results


def _set_worker(state: Mapping[str, Any]) -> None:
    _WORKER.clear()
    _WORKER.update(state)
    if isinstance(state.get("learned"), str | Path):  # a saved task: what a user replays
        from demoskill.task import Task

        _WORKER["learned"] = Task.load(state["learned"])


# -- demonstrations ---------------------------------------------------------------------------
def _demonstrate_one(config: Any) -> tuple[Any, list[np.ndarray] | None]:
    from demoskill.viz.video import run_frames

    task = _WORKER["task"]
    recording = task.record_demonstration(config)
    frames = None
    if _WORKER["video"]:
        frames = run_frames(task, recording.run, VIDEO_FPS, DEMO_VIDEO_SPEED, **_video_view(task))
    return task.demonstration(recording), frames


def demonstrate(
    task: Any, configs: Sequence[Any], jobs: int = 1, video: bool = False
) -> tuple[list[Any], list[list[np.ndarray]] | None]:
    """The scripted demonstrator's raw recordings in ``configs`` (same result for any
    ``jobs``), and with ``video`` the frames of each, played :data:`DEMO_VIDEO_SPEED` times
    faster than real time."""
    out = parallel_map(
        _demonstrate_one, configs, jobs, _set_worker, ({"task": task, "video": video},)
    )
    demos = [demo for demo, _ in out]
    return demos, [frames for _, frames in out] if video else None


def _video_view(task: Any) -> dict[str, Any]:
    from demoskill.sim.render import DEFAULT_VIEW

    width, height = VIDEO_SIZE
    return {"camera": task.view or DEFAULT_VIEW, "width": width, "height": height}


# -- replay trials ----------------------------------------------------------------------------
def run_trial(
    task: Any, learned: Any, config: Any, figure: bool = False, video: bool = False
) -> dict[str, Any]:
    """Replay ``learned`` (``.plan(scene)``) in ``config`` with physics and check success.

    Returns a record: ``scene``, ``config``, ``success``, ``reason`` (``"ok"`` or the stage and
    what went wrong), ``demo_used``, ``frames`` and ``skills`` of the replayed segments,
    ``check`` (the task's measurements), ``sensed`` (its own readings), per-stage seconds;
    with ``figure``, ``"images"``: the start and the state at the end of every executed
    segment (the last after the hold time); with ``video``, ``"video"``: the run's frames.
    """
    from demoskill.robot.panda import PandaKinematics
    from demoskill.robot.trajectory import plan_to_joint_trajectory
    from demoskill.sim.task import CONTROL_RATE

    record: dict[str, Any] = {"scene": config.name, "config": config.to_dict(), "success": False}
    stage, began = "replay", time.perf_counter()
    try:
        plan = learned.plan(task.scene(config))
        record.update(
            demo_used=plan.demo_name, frames=list(plan.frames), skills=list(plan.segment_skills)
        )
        record["replay_s"] = round(time.perf_counter() - began, 3)
        stage, began = "inverse kinematics", time.perf_counter()
        trajectory = plan_to_joint_trajectory(plan, PandaKinematics(), rate=CONTROL_RATE)
        record["ik_s"] = round(time.perf_counter() - began, 3)
        stage, began = "execution", time.perf_counter()
        run = task.execute(trajectory, config)
        record["execute_s"] = round(time.perf_counter() - began, 3)
    except DemoskillError as exc:
        record.update(reason=f"{stage} failed: {exc}", sensed=[])
        return record
    record.update(success=bool(run.success), reason=run.check.reason)
    record.update(check=jsonable(run.check.details), sensed=run.sensed.tolist())
    record["plan_duration_s"] = round(float(plan.times[-1] - plan.times[0]), 3)
    if figure:
        from demoskill.sim.render import render_run

        ends = [plan.times[plan.segment_end(k)] - plan.times[0] for k in range(plan.n_segments)]
        times = [0.0, *ends[:-1], run.times[-1]]
        record["images"] = render_run(task, run, times, **_video_view(task))
    if video:
        from demoskill.viz.video import run_frames

        record["video"] = run_frames(task, run, VIDEO_FPS, **_video_view(task))
    return record


def _trial_in_worker(job: tuple[Any, bool, bool]) -> dict[str, Any]:
    """One trial; its warnings (e.g. a DMP that stopped at its time cap) are kept in the
    record's ``"warnings"`` rather than printed, so that 100 scenes stay readable."""
    config, figure, video = job
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        record = run_trial(_WORKER["task"], _WORKER["learned"], config, figure, video)
    record["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    return record


def run_trials(
    task: Any,
    learned: Any,
    configs: Sequence[Any],
    jobs: int = 1,
    figures: Sequence[str] = (),
    video: str | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """:func:`run_trial` in every configuration, in ``jobs`` processes, results in order.

    ``learned``: the task (anything with ``plan(scene)``), or the folder it was saved in
    (:meth:`demoskill.Task.save`), which every worker loads. ``figures``: names of the
    configurations whose records get Figure 4 images; ``video``: the name of the one whose
    record gets a video. ``progress``: a bar on a terminal.
    """
    from tqdm import tqdm

    jobs_ = [(c, c.name in figures, c.name == video) for c in configs]
    state = {"task": task, "learned": learned}
    with tqdm(total=len(configs), desc="scenes", unit="scene", disable=not progress) as bar:

        def done(record: dict[str, Any]) -> None:
            bar.update(1)
            bar.set_postfix_str(f"{record['scene']}: {'ok' if record['success'] else 'FAIL'}")

        return parallel_map(_trial_in_worker, jobs_, jobs, _set_worker, (state,), done)


def trial_summary(trials: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """``{"trials", "successes", "success_rate", "records"}`` of trials, without images."""
    hidden = ("images", "video")
    n_ok = int(sum(t["success"] for t in trials))
    return {
        "trials": len(trials),
        "successes": n_ok,
        "success_rate": n_ok / len(trials) if trials else None,
        "records": [{k: v for k, v in t.items() if k not in hidden} for t in trials],
    }


# -- settings and bookkeeping -----------------------------------------------------------------
def check_settings(**values: tuple[Any, int]) -> None:
    """Each ``name=(value, lowest)`` must be an integer (not a bool) of at least ``lowest``.

    Raises
    ------
    SimulationError
        Naming the first setting that is not.
    """
    for name, (value, low) in values.items():
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise SimulationError(f"{name} must be an integer >= {low}; got {value!r}")


def check_choice(name: str, value: Any, choices: Sequence[Any]) -> None:
    """``value`` must be one of ``choices`` (:class:`SimulationError` naming them otherwise)."""
    if value not in choices:
        raise SimulationError(
            f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}"
        )


#: The segmenters an experiment can learn with (``--segmenter``): the estimator whose settings
#: :func:`demoskill.learn` uses (``learn(..., segmenter=...)``).
SEGMENTERS = ("default", "paper", "framed", "tabletop")


def make_segmenter(segmenter: Any) -> Any:
    """A fresh :class:`~demoskill.segment.estimator.BPARHMM` for an experiment's learn.

    ``segmenter`` is a name of :data:`SEGMENTERS` (``"default"`` ``BPARHMM()``, ``"paper"``
    ``BPARHMM.paper()``, Fox et al.'s settings, ``"framed"`` skills with latent reference
    frames, ``BPARHMM.framed()``, ``"tabletop"`` the tabletop view, ``BPARHMM.tabletop()``) or
    a configured ``BPARHMM``, whose settings are copied
    (an unfitted estimator with the same ``get_params()``; the given one is not changed).
    """
    from demoskill.segment.estimator import BPARHMM

    check_segmenter(segmenter)
    if isinstance(segmenter, BPARHMM):
        return type(segmenter)(**segmenter.get_params())
    presets = {"paper": BPARHMM.paper, "framed": BPARHMM.framed, "tabletop": BPARHMM.tabletop}
    return presets.get(segmenter, BPARHMM)()


def check_segmenter(segmenter: Any) -> None:
    """``segmenter`` must be a name of :data:`SEGMENTERS` or a ``BPARHMM`` whose settings
    are valid (:class:`SimulationError` otherwise, before any work)."""
    from demoskill.segment.estimator import BPARHMM

    if isinstance(segmenter, BPARHMM):
        try:
            segmenter.check_settings()
        except DemoskillError as exc:
            raise SimulationError(f"segmenter: {exc}") from None
    else:
        if not isinstance(segmenter, str):
            raise SimulationError(
                f"segmenter must be one of {', '.join(SEGMENTERS)} or a BPARHMM; got "
                f"{type(segmenter).__name__}"
            )
        check_choice("segmenter", segmenter, SEGMENTERS)


def segmenter_name(segmenter: Any) -> str:
    """What ``results["settings"]["segmenter"]`` records: the name, or ``"custom"`` for a
    configured ``BPARHMM`` (its settings are in ``results["segmenter_settings"]``)."""
    return segmenter if isinstance(segmenter, str) else "custom"


class ExperimentRun:
    """One experiment's output folder, stage timer and bookkeeping.

    Parameters
    ----------
    name : str
        The experiment (``results["experiment"]``).
    out_dir : path
        Created if needed.
    settings : mapping
        What the run was asked (``results["settings"]`` and the command line in the report).
    progress : bool
        Stage lines on standard error.
    """

    def __init__(self, name: str, out_dir: Any, settings: Mapping[str, Any], progress: bool):
        self.name = name
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.settings = dict(settings)
        self.timer = StageTimer(verbose=progress)
        self.bars = progress and _stderr_is_terminal()
        self._load_start = load_average()

    @contextmanager
    def stage(self, name: str, detail: str = "") -> Iterator[None]:
        with self.timer.stage(name, detail):
            yield

    @property
    def command(self) -> str:
        """The command line that repeats the run (a segmenter configured in Python has no
        command-line form: it is left out and said so; its settings are in the report)."""
        custom = self.settings.get("segmenter") == "custom"
        options = " ".join(
            f"--{k.replace('n_random', 'random').replace('_', '-')} {v}"
            for k, v in self.settings.items()
            if not (custom and k == "segmenter")
        )
        command = f"demoskill experiment {self.name} --out DIR {options}"
        return command + (
            " (with a BPARHMM configured in Python as the segmenter)" if custom else ""
        )

    def save_demos(self, demos: Sequence[Any], folder: str = "demos") -> None:
        """The raw recordings, ``<folder>/<name>.npz`` (with scenes and true phases)."""
        from demoskill.io import save_demonstration

        (self.out / folder).mkdir(parents=True, exist_ok=True)
        for demo in demos:
            save_demonstration(demo, self.out / folder / f"{demo.name}.npz")

    def save_learned(self, learned: Any) -> Path:
        """The learned task, ``task/`` (:meth:`demoskill.Task.save`); returns its folder."""
        learned.save(self.out / "task")
        return self.out / "task"

    def save_video(self, frames: Sequence[np.ndarray], stem: str) -> dict[str, str]:
        """``<stem>.mp4`` and a half-size ``<stem>.gif`` (for viewers that play no MP4)."""
        from demoskill.viz.video import write_video

        write_video(frames, self.out / f"{stem}.mp4", VIDEO_FPS)
        write_video([f[::2, ::2] for f in frames], self.out / f"{stem}.gif", VIDEO_FPS)
        return {"mp4": f"{stem}.mp4", "gif": f"{stem}.gif"}

    def save_videos(self, clips: Sequence[Sequence[np.ndarray]], replay: Mapping[str, Any]) -> dict:
        """The demonstrations side by side, and the replay of one trial (``replay["video"]``):
        ``{"demos_video": files, "replay_video": files}`` (see :meth:`save_video`)."""
        from demoskill.viz.video import tile_clips

        return {
            "demos_video": self.save_video(tile_clips(clips), "demonstrations"),
            "replay_video": self.save_video(replay["video"], f"replay_{replay['scene']}"),
        }

    def header(self) -> dict[str, Any]:
        return {"experiment": self.name, "settings": self.settings, "command": self.command}

    def finish(self, results: dict[str, Any], write_report: Callable[..., Path]) -> dict:
        """Add the timings and machine to ``results``, write ``results.json`` and the report."""
        results.update(
            timings_s=self.timer.to_dict(),
            wall_time_s=round(self.timer.total, 2),
            machine={
                "cpus": os.cpu_count(),
                "load_average_start": self._load_start,
                "load_average_end": load_average(),
                "python": platform.python_version(),
                "demoskill": __version__,
            },
        )
        write_text_atomic(self.out / "results.json", json.dumps(results, indent=1) + "\n")
        write_report(self.out, results, self.timer)
        return results


def _stderr_is_terminal() -> bool:
    import sys

    return sys.stderr.isatty()
