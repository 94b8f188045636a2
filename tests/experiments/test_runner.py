"""The trial runner every experiment shares: settings checks, worker processes, bookkeeping."""

from __future__ import annotations

import json
import operator

import pytest

from demoskill import limits
from demoskill.exceptions import SimulationError
from demoskill.experiments import library, protocol
from demoskill.experiments.library import LibraryExperiment
from demoskill.experiments.pickplace import PickPlaceExperiment
from demoskill.experiments.runner import (
    ExperimentRun,
    check_choice,
    check_settings,
    parallel_map,
    trial_summary,
)
from demoskill.segment.estimator import BPARHMM


def test_check_settings_names_the_first_bad_setting():
    check_settings(n_random=(0, 0), chains=(2, 1))
    for bad in (-1, True, 1.5, "3"):
        with pytest.raises(
            SimulationError, match=rf"n_random must be an integer >= 0; got {bad!r}"
        ):
            check_settings(chains=(2, 1), n_random=(bad, 0))
    with pytest.raises(SimulationError, match="chains must be an integer >= 1; got 0"):
        check_settings(chains=(0, 1))
    check_choice("segmentation", "truth", ("bparhmm", "truth"))
    with pytest.raises(SimulationError, match="segmentation must be one of bparhmm, truth"):
        check_choice("segmentation", "guess", ("bparhmm", "truth"))


def test_parallel_map_keeps_the_order_whatever_the_number_of_workers():
    items = list(range(7))
    done = []
    assert parallel_map(operator.neg, items, jobs=2, on_done=done.append) == [-i for i in items]
    assert done == [-i for i in items]
    assert parallel_map(operator.neg, items, jobs=1) == [-i for i in items]


def test_trial_summary_counts_and_drops_the_pictures():
    trials = [{"scene": "a", "success": True, "images": [0]}, {"scene": "b", "success": False}]
    summary = trial_summary(trials)
    assert summary == {
        "trials": 2,
        "successes": 1,
        "success_rate": 0.5,
        "records": [{"scene": "a", "success": True}, {"scene": "b", "success": False}],
    }
    assert trial_summary([])["success_rate"] is None


def test_experiment_run_writes_results_with_the_run_information(tmp_path):
    run = ExperimentRun("demo-exp", tmp_path / "out", {"n_random": 3, "robust_runs": 2}, False)
    assert run.command == "demoskill experiment demo-exp --out DIR --random 3 --robust-runs 2"
    with run.stage("work"):
        pass
    written = {}

    def report(out, results, timer):
        written.update(out=out, keys=set(results))
        return out / "report.md"

    results = run.finish(run.header() | {"answer": 42}, report)
    on_disk = json.loads((tmp_path / "out" / "results.json").read_text())
    assert on_disk == json.loads(json.dumps(results))
    assert on_disk["answer"] == 42 and on_disk["settings"] == {"n_random": 3, "robust_runs": 2}
    assert set(on_disk["timings_s"]) == {"work"} and on_disk["machine"]["cpus"] >= 1
    assert written["out"] == tmp_path / "out" and "wall_time_s" in written["keys"]


class _Started(Exception):
    """Raised where an experiment would start its work, after it chose its workers."""


def _stop(*args: object, **kwargs: object) -> None:
    raise _Started


@pytest.mark.parametrize("experiment", [PickPlaceExperiment, LibraryExperiment])
def test_an_experiment_starts_as_many_workers_as_the_segmenter(experiment, tmp_path, monkeypatch):
    """One rule (limits.worker_count): ``jobs`` or all CPUs, at most DEMOSKILL_MAX_JOBS."""
    monkeypatch.setattr(protocol, "ExperimentRun", _stop)
    monkeypatch.setattr(library, "ExperimentRun", _stop)
    cpus = limits.available_cpus()
    cases = [(None, None, cpus), (None, "1", 1), (cpus + 5, None, cpus), (1, None, 1),
             (cpus + 5, str(cpus + 2), cpus + 2), (None, str(cpus + 2), cpus)]  # fmt: skip
    for jobs, variable, expected in cases:
        if variable is None:
            monkeypatch.delenv(limits.JOBS_VARIABLE, raising=False)
        else:
            monkeypatch.setenv(limits.JOBS_VARIABLE, variable)
        run = experiment(out_dir=tmp_path, jobs=jobs, progress=False, video=False)
        with pytest.raises(_Started):
            run.run()
        assert run.jobs == expected == BPARHMM(n_chains=10**6, n_jobs=jobs)._workers()
    with pytest.raises(SimulationError, match="jobs must be an integer >= 1; got 0"):
        experiment(out_dir=tmp_path, jobs=0, progress=False, video=False).run()
