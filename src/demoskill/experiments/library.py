"""Experiment 2 of Niekum et al. (2012): segmenting one new demonstration with a skill library.

The paper (section V-B) simulates a library "by providing the robot with a pre-segmented
demonstration of the previous experiment", gives it a single new demonstration of the task and
checks that every skill of the new demonstration is recognised as a library skill. Here, in
the MuJoCo pick-and-place scene of :mod:`demoskill.sim.pickplace`:

1. *Library* (``given``): the scripted demonstration in the first demonstration configuration
   of Experiment 1, its labels fixed from the demonstrator's true phases grouped by
   :data:`LIBRARY_STEPS` into three skills by kind of motion: ``reach`` (from home to above a
   block), ``manipulate`` (descend, close or open the gripper, lift) and ``home`` (return).
   This is the grouping of the paper's Figure 4, where picking and placing are one skill ("in
   both skills, the arm moves down toward an object, changes the gripper pose, and moves back
   upward"); reaching for the red and for the green block are the same motion in different
   frames, which one demonstration cannot tell apart by dynamics. The finer 5-skill
   grouping of Experiment 1's oracle (:data:`~demoskill.experiments.pickplace.
   ORACLE_STEPS`) is an option (``grouping="oracle"``).
2. *Library* (``learned``): the library Experiment 1 learns: the task
   :func:`demoskill.learn` makes of its 5 demonstrations (learned here, 10 x 1000 by
   default, or Experiment 1's saved ``task/``), added to an empty library; its steps are
   :data:`FINE_STEPS` (each oracle step on its own).
3. *New demonstration*, per seed: the scripted demonstrator in a random configuration in the
   arrangement of the library's demonstrations, the red block to the left of the green one
   (:meth:`demoskill.sim.pickplace.PickPlace.random_configurations`; a reach to the right is
   another AR skill, docs/segmentation.md), learned with ``demoskill.learn([demo],
   library=library)`` (its skills as known features, :mod:`demoskill.segment.known`).
4. *Score* (majority overlap with the demonstrator's true phases): the new demonstration's
   segments are its true steps (runs of one step of the grouping, 6 of them); a segment is
   *recognised* when the label covering most of its rows is an *expected* library skill of
   its step: a skill the library itself gave that step (:func:`expected_skills`; ``given``:
   the step's one skill; ``learned``: for each of Experiment 1's demonstrations, the library
   label covering most of the step's rows there). A seed passes when every segment is
   recognised (:func:`score_recognition`, which also gives the stricter view per *estimated*
   segment, where a fragment of one or two rows at a boundary counts as a segment).
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._random import spawn_seeds
from demoskill.demo import Demonstration
from demoskill.exceptions import SimulationError
from demoskill.experiments.pickplace import ORACLE_STEPS
from demoskill.experiments.runner import (
    ExperimentRun,
    check_choice,
    check_segmenter,
    check_settings,
    demonstrate,
    make_segmenter,
    segmenter_name,
)
from demoskill.experiments.scoring import phase_index_of_rows, true_phases
from demoskill.library import SkillLibrary
from demoskill.limits import worker_count
from demoskill.segment.result import Segmentation
from demoskill.viz.video import tile_clips

EXPERIMENT = "library"

#: The kind of motion of each step of Experiment 1's oracle (see the module docstring).
MOTION = {"reach_red": "reach", "pick_red": "manipulate", "home": "home",
          "reach_green": "reach", "place_green": "manipulate"}  # fmt: skip
#: The library's skills: the oracle steps grouped by kind of motion; steps with the same name
#: are one skill.
LIBRARY_STEPS = tuple((MOTION[name], phases) for name, phases in ORACLE_STEPS)
#: Every step of Experiment 1's oracle on its own (the two returns home apart): the steps whose
#: expected skill the ``learned`` library is asked for (each by its majority library label).
FINE_STEPS = tuple((phases[0] if name == "home" else name, phases) for name, phases in ORACLE_STEPS)

GROUPINGS = {"motion": LIBRARY_STEPS, "oracle": ORACLE_STEPS}
VARIANTS = ("given", "learned")
#: New demonstrations shown in the report's video.
VIDEO_DEMOS = 3


# -- the true steps -----------------------------------------------------------------------------
def step_labels(
    demo: Demonstration, steps: Sequence[tuple[str, Sequence[str]]] = LIBRARY_STEPS
) -> np.ndarray:
    """Per row, the index of its step's skill (skills numbered by first appearance in
    ``steps``; steps with the same name share one)."""
    names = list(dict.fromkeys(name for name, _ in steps))
    skill_of = {phase: names.index(step) for step, members in steps for phase in members}
    phases = true_phases(demo)
    missing = [p for p, _, _ in phases if p not in skill_of]
    if missing:
        raise SimulationError(f"demonstration {demo.name!r} has phases {missing} no step names")
    rows = phase_index_of_rows(demo.times, phases)
    return np.array([skill_of[phases[i][0]] for i in rows], dtype=np.int64)


def given_library(
    demo: Demonstration,
    steps: Sequence[tuple[str, Sequence[str]]] = LIBRARY_STEPS,
    order: int = 1,
    segmenter: Any = None,
) -> SkillLibrary:
    """A library from one pre-segmented demonstration, through the public path: the task
    ``demoskill.learn([demo], segmentation=...)`` learns with the labels of the true phases
    (the paper's "pre-segmented demonstration"), added to an empty library.

    ``demo`` is at the rate learn segments at (a recording preprocessed as learn preprocesses
    it), so that the labels are one per row; it is not preprocessed again. Skill ``k`` of the
    library is the ``k``-th distinct step name, named after it. ``order`` is the AR order of
    the library's skills (that of the segmenter the library will be used with); the
    library's statistics are in ``segmenter``'s view (``BPARHMM.normalizer_for``; default
    ``BPARHMM()``'s, the recorded channels).
    """
    import demoskill

    names = _names(steps)
    seg = Segmentation.from_labels(
        [step_labels(demo, steps)], names=[demo.name], settings={"order": int(order)}
    )
    task = demoskill.learn(
        [demo], segmentation=seg, name="given", preprocess="none", segmenter=segmenter
    )
    library = SkillLibrary()
    stored = library.add(task)
    for skill, library_id in stored.skill_map.items():
        library.rename_skill(library_id, names[skill])
    return library


def expected_skills(
    library: SkillLibrary, steps: Sequence[tuple[str, Sequence[str]]]
) -> dict[int, list[int]]:
    """Step skill index -> the library skills that step was given in the library: for each
    library demonstration, the library label covering most of the step's rows there (sorted,
    distinct). One pre-segmented demonstration gives one skill per step."""
    found: dict[int, set[int]] = {}
    for task in library.tasks:
        for demo, seg in zip(task.demos, task.segmentation.demos, strict=True):
            truth = step_labels(demo, steps)
            for step in np.unique(truth):
                values, counts = np.unique(seg.labels[truth == step], return_counts=True)
                found.setdefault(int(step), set()).add(int(values[np.argmax(counts)]))
    return {step: sorted(ids) for step, ids in sorted(found.items())}


# -- scoring ------------------------------------------------------------------------------------
def score_recognition(
    demo: Demonstration,
    seg: Segmentation,
    expected: dict[int, list[int]],
    steps: Sequence[tuple[str, Sequence[str]]],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Which segments of the new demonstration got an expected library skill, in two views.

    Per true segment (a run of one step of ``steps``): its majority label, that label's
    library skill (``None`` = a new skill), the expected library skills, recognised;
    ``overlap`` is the share of its rows that carry the majority label. And the stricter view,
    per *estimated* segment (a fragment of a few rows at a boundary counts as a segment here):
    its rows, label, library skill, the true step covering most of its rows, that step's
    expected skills, recognised. Returns ``(per true segment, per estimated segment)``.
    """
    known = {int(k): int(v) for k, v in seg.settings.get("known_skills", {}).items()}
    truth, labels, names = step_labels(demo, steps), seg.demos[0].labels, _names(steps)
    cuts = np.flatnonzero(np.diff(truth)) + 1
    per_step = []
    for a, b in zip([0, *cuts], [*cuts, truth.size], strict=True):
        values, counts = np.unique(labels[a:b], return_counts=True)
        label, step = int(values[np.argmax(counts)]), int(truth[a])
        per_step.append({
            "step": names[step], "start": int(a), "end": int(b), "label": label,
            "overlap": round(float(counts.max() / (b - a)), 3),
            "library_skill": known.get(label), "expected_skills": list(expected[step]),
            "recognised": known.get(label) in expected[step],
        })  # fmt: skip
    per_segment = []
    for s in seg.segments(0):
        values, counts = np.unique(truth[s.start : s.end], return_counts=True)
        step, assigned = int(values[np.argmax(counts)]), known.get(int(s.skill))
        per_segment.append({
            "start": int(s.start), "end": int(s.end), "label": int(s.skill),
            "library_skill": assigned, "true_step": names[step],
            "expected_skills": list(expected[step]), "recognised": assigned in expected[step],
        })  # fmt: skip
    return per_step, per_segment


def _names(steps: Sequence[tuple[str, Sequence[str]]]) -> list[str]:
    return list(dict.fromkeys(name for name, _ in steps))


# -- the experiment -----------------------------------------------------------------------------
@dataclass
class LibraryExperiment:
    """Experiment 2's settings and protocol (:meth:`run`).

    Parameters
    ----------
    out_dir : path
        Receives ``results.json``, ``report.md``, the figures, the video and the new
        demonstrations' segmentations (``segmentations/<variant>_seed<i>.json``).
    seeds : int
        Repetitions: each segments a new demonstration (its own random configuration) with its
        own sampler seed.
    seed : int
        Seeds the configurations and the samplers (independent streams).
    chains, iters : int
        BP-AR-HMM chains and sweeps for the new demonstration (best chain kept).
    jobs : int, optional
        Worker processes (default all CPUs, at most :func:`demoskill.limits.max_jobs`:
        :func:`demoskill.limits.worker_count`); results do not depend on it.
    grouping : {"motion", "oracle"}
        Steps of the ``given`` library (:data:`LIBRARY_STEPS` or Experiment 1's oracle steps).
    variants : sequence of {"given", "learned"}
    exp1_dir : path, optional
        An Experiment 1 output folder (its saved ``task/``) for the ``learned`` library;
        default: learn Experiment 1's task here with ``exp1_chains`` x ``exp1_iters`` sweeps.
    progress, video : bool
        Stage lines on standard error; the video of the first new demonstrations.
    segmenter : {"default", "paper", "framed", "tabletop"} or BPARHMM
        The segmenter settings of every :func:`demoskill.learn` the experiment runs (the
        learned library's and the new demonstrations'; :func:`~demoskill.experiments.
        runner.make_segmenter`).
    """

    out_dir: str | os.PathLike[str]
    seeds: int = 10
    seed: int = 0
    chains: int = 10
    iters: int = 1000
    jobs: int | None = None
    grouping: str = "motion"
    variants: Sequence[str] = VARIANTS
    exp1_dir: str | os.PathLike[str] | None = None
    exp1_chains: int = 10
    exp1_iters: int = 1000
    progress: bool = True
    video: bool = True
    segmenter: Any = "default"

    def settings(self) -> dict[str, Any]:
        """What the run was asked (``results["settings"]``, the command in the report)."""
        keys = ("seeds", "seed", "chains", "iters", "jobs", "segmenter", "grouping", "variants",
                "exp1_dir", "exp1_chains", "exp1_iters")  # fmt: skip
        values = {k: getattr(self, k) for k in keys}
        exp1 = self.exp1_dir
        return values | {"variants": list(self.variants), "exp1_dir": exp1 and str(exp1),
                         "segmenter": segmenter_name(self.segmenter)}  # fmt: skip

    def check(self) -> None:
        """Refuse bad settings before any work."""
        counts = ("seeds", "chains", "iters", "exp1_chains", "exp1_iters")
        counts += ("jobs",) if self.jobs is not None else ()
        check_settings(**{k: (getattr(self, k), 1) for k in counts})
        check_choice("grouping", self.grouping, tuple(GROUPINGS))
        check_segmenter(self.segmenter)
        if not self.variants or any(v not in VARIANTS for v in self.variants):
            raise SimulationError(
                f"variants must be a non-empty subset of {VARIANTS}; got {self.variants}"
            )

    def libraries(self, run: ExperimentRun, task: Any, exp1_seed: Any) -> dict[str, tuple]:
        """``{variant: (library, the steps its expected skills are asked for)}``."""
        from demoskill.preprocess import preprocess_paper

        libraries = {}
        if "given" in self.variants:
            with run.stage("library given", "(one pre-segmented demonstration)"):
                first = demonstrate(task, task.demonstration_configurations()[:1])[0]
                # labels per row of the demonstration as learn segments it (10 Hz)
                steps = GROUPINGS[self.grouping]
                segmenter = make_segmenter(self.segmenter)  # the skills' AR order and view
                libraries["given"] = (
                    given_library(preprocess_paper(first)[0], steps, segmenter.order, segmenter),
                    steps,
                )
        if "learned" in self.variants:
            with run.stage("library learned", "(Experiment 1's task)"):
                library = self.experiment1_library(task, exp1_seed)
                libraries["learned"] = (library, FINE_STEPS)
        return libraries

    def experiment1_library(self, task: Any, seed: Any) -> SkillLibrary:
        """The library Experiment 1 learns: its task (saved in ``exp1_dir/task``, or learned
        here from its 5 demonstrations) added to an empty library."""
        import demoskill

        if self.exp1_dir is not None:
            learned = demoskill.Task.load(Path(self.exp1_dir) / "task")
        else:
            demos = demonstrate(task, task.demonstration_configurations(), self.jobs)[0]
            learned = demoskill.learn(demos, chains=self.exp1_chains, iters=self.exp1_iters,
                                      seed=seed, jobs=self.jobs,
                                      segmenter=make_segmenter(self.segmenter))  # fmt: skip
        library = SkillLibrary()
        library.add(learned, "pick-place")
        return library

    def run(self) -> dict[str, Any]:
        """Run Experiment 2 end to end; returns the content of ``results.json``."""
        from demoskill.experiments.library_report import write_figures, write_report
        from demoskill.sim.pickplace import PickPlace

        self.check()
        self.jobs = worker_count(self.jobs)
        run = ExperimentRun(EXPERIMENT, self.out_dir, self.settings(), self.progress)
        task = PickPlace()
        scene_seed, sampler_seed, exp1_seed = spawn_seeds(self.seed, 3)
        # in the arrangement the libraries were shown: an AR skill is a direction of motion
        configs = task.random_configurations(self.seeds, scene_seed, red_left_of_green=True)
        with run.stage("demonstrate", f"({self.seeds} new demonstrations)"):
            new_demos, clips = demonstrate(task, configs, self.jobs, video=self.video)
        libraries = self.libraries(run, task, exp1_seed)
        sampler_seeds = spawn_seeds(sampler_seed, self.seeds)
        results: dict[str, Any] = run.header() | {"variants": {}}
        (run.out / "segmentations").mkdir(exist_ok=True)
        for name, (library, steps) in libraries.items():
            expected = expected_skills(library, steps)
            detail = f"({self.seeds} x {self.chains} chains x {self.iters} sweeps)"
            with run.stage(f"segment ({name})", detail):
                runs, tasks = self.recognise(library, new_demos, configs, sampler_seeds,
                                             expected, steps)  # fmt: skip
            for index, learned in enumerate(tasks):
                learned.segmentation.save(run.out / "segmentations" / f"{name}_seed{index}.json")
            results["variants"][name] = _variant_summary(library, expected, steps, runs)
            results["segmenter_settings"] = tasks[0].settings["segmenter"]
        with run.stage("figures"):
            results["figures"] = write_figures(run.out, [t.demos[0] for t in tasks], results)
            if self.video:  # the first new demonstrations side by side (nothing is replayed)
                frames = tile_clips(clips[:VIDEO_DEMOS])
                results["figures"]["demos_video"] = run.save_video(frames, "demonstrations")
        run.finish(results, write_report)
        for name, v in results["variants"].items():
            run.timer.say(
                f"{name}: every segment recognised in {v['seeds_all_recognised']}/{self.seeds} "
                f"seeds, segment recognition {v['recognition_rate']:.0%}"
            )
        return results

    def recognise(self, library, demos, configs, seeds, expected, steps) -> tuple[list, list]:
        """Learn each new demonstration with ``library`` (``demoskill.learn([demo],
        library=library)``) and score it; returns the per-seed records and the tasks."""
        import demoskill

        runs, tasks = [], []
        for index, (demo, config, s) in enumerate(zip(demos, configs, seeds, strict=True)):
            began = time.perf_counter()
            learned = demoskill.learn([demo], chains=self.chains, iters=self.iters, seed=s,
                                      jobs=self.jobs, library=library,
                                      segmenter=make_segmenter(self.segmenter))  # fmt: skip
            wall = time.perf_counter() - began
            segments, estimated = score_recognition(learned.demos[0], learned.segmentation,
                                                    expected, steps)  # fmt: skip
            recognised = [s["recognised"] for s in segments]
            runs.append({
                "seed_index": index, "configuration": config.to_dict(), "segments": segments,
                "recognised": recognised, "all_recognised": bool(all(recognised)),
                "recognition_rate": round(float(np.mean(recognised)), 4),
                "estimated_segments": estimated,
                "estimated_all_recognised": bool(all(s["recognised"] for s in estimated)),
                "wall_time_s": round(wall, 3),
            })  # fmt: skip
            tasks.append(learned)
        return runs, tasks


def run_library_experiment(out_dir: str | os.PathLike[str], **settings: Any) -> dict[str, Any]:
    """Run Experiment 2 end to end into ``out_dir`` (settings: :class:`LibraryExperiment`);
    returns the content of ``results.json``: per variant ``runs`` (per seed ``segments``,
    ``recognised``, ``recognition_rate``, ``wall_time_s``), ``seeds_all_recognised``."""
    return LibraryExperiment(out_dir, **settings).run()


def _variant_summary(library, expected, steps, runs) -> dict[str, Any]:
    names = list(dict.fromkeys(name for name, _ in steps))
    recognised = [r for run in runs for r in run["recognised"]]
    return {
        "library": {
            "skills": [
                {"id": s.id, "name": s.name, "steps": s.stats.n, "segments": s.n_segments}
                for s in library.skills
            ],
            "expected": {names[k]: v for k, v in sorted(expected.items())},
        },
        "runs": runs,
        "seeds_all_recognised": int(sum(run["all_recognised"] for run in runs)),
        "seeds_all_estimated_recognised": int(sum(run["estimated_all_recognised"] for run in runs)),
        "recognition_rate": round(float(np.mean(recognised)), 4),
        "wall_time_s": round(float(sum(run["wall_time_s"] for run in runs)), 3),
    }
