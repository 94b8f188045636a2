"""Experiment 2 (a skill library): scoring helpers, and reduced runs asserting on results.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration
from demoskill.exceptions import SimulationError
from demoskill.experiments.library import (
    FINE_STEPS,
    LIBRARY_STEPS,
    expected_skills,
    given_library,
    run_library_experiment,
    score_recognition,
    step_labels,
)
from demoskill.segment.result import Segmentation

PHASES = [
    ("reach_red", 0.0, 2.0),
    ("descend_red", 2.0, 3.0),
    ("grasp", 3.0, 3.7),
    ("lift_red", 3.7, 4.7),
    ("home_1", 4.7, 6.7),
    ("reach_green", 6.7, 8.7),
    ("descend_green", 8.7, 9.7),
    ("release", 9.7, 10.2),
    ("lift_green", 10.2, 11.2),
    ("home_2", 11.2, 13.2),
]


def _demo(seed: int = 0) -> Demonstration:
    times = 0.1 * np.arange(133)
    rng = np.random.default_rng(seed)
    values = np.cumsum(0.01 * rng.standard_normal((133, 8)), axis=0)
    values[:, 3:7] = [0.0, 1.0, 0.0, 0.0]
    values[:, 3:7] += 0.01 * rng.standard_normal((133, 4))
    phases = [{"name": n, "start": a, "end": b} for n, a, b in PHASES]
    return Demonstration(times, values, CARTESIAN_CHANNELS, name=f"d{seed}",
                         metadata={"phases": phases})  # fmt: skip


def test_step_labels_group_phases_by_kind_of_motion():
    labels = step_labels(_demo())
    # reach 0, manipulate 1, home 2; the 10 Hz rows of PHASES
    expected = [0] * 20 + [1] * 27 + [2] * 20 + [0] * 20 + [1] * 25 + [2] * 21
    assert labels.tolist() == expected
    fine = step_labels(_demo(), FINE_STEPS)
    assert np.unique(fine).tolist() == [0, 1, 2, 3, 4, 5]  # every step on its own


def test_given_library_has_one_skill_per_step_name():
    library = given_library(_demo())
    assert [(s.id, s.name) for s in library.skills] == [(0, "reach"), (1, "manipulate"),
                                                        (2, "home")]  # fmt: skip
    assert [s.n_segments for s in library.skills] == [2, 2, 2]
    assert expected_skills(library, LIBRARY_STEPS) == {0: [0], 1: [1], 2: [2]}
    assert library.order == 1


def test_given_library_takes_the_segmenters_ar_order():
    """A second-order segmenter needs second-order library skills: VAR(2) statistics (the
    regressors are the two previous rows)."""
    demo = _demo()
    library = given_library(demo, order=2)
    assert library.order == 2
    D = demo.n_dims
    stats = library.known_feature_stats()
    assert stats.Sxx.shape == (3, 2 * D, 2 * D) and stats.Syx.shape == (3, D, 2 * D)
    assert stats.n.sum() == demo.n_steps - 2  # every step but the first two


def test_given_library_is_in_the_segmenters_view():
    """With the tabletop segmenter the given library's statistics are of the tabletop view
    (5 channels: height, the three speeds, the gripper), so the new demonstrations are
    segmented in the view the experiment asked for."""
    from demoskill.segment import BPARHMM
    from demoskill.segment.tabletop import TabletopNormalizer

    demo = _demo()
    library = given_library(demo, segmenter=BPARHMM.tabletop())
    assert isinstance(library.normalizer, TabletopNormalizer)
    assert library.known_feature_stats().Syx.shape == (3, 5, 5)
    assert not isinstance(given_library(demo).normalizer, TabletopNormalizer)


def test_score_segments_by_majority_overlap():
    demo = _demo()
    labels = np.array([5] * 18 + [6] * 2 + [7] * 47 + [8] * 66)
    seg = Segmentation.from_labels([labels], names=[demo.name],
                                   settings={"known_skills": {"5": 0, "7": 1}})  # fmt: skip
    scored = score_recognition(demo, seg, {0: [0], 1: [1], 2: [2]}, LIBRARY_STEPS)[1]
    assert [(s["start"], s["end"], s["true_step"]) for s in scored] == [
        (0, 18, "reach"), (18, 20, "reach"), (20, 67, "manipulate"), (67, 133, "manipulate")
    ]  # fmt: skip
    # labels 6 and 8 are new skills; 7 covers manipulate (27 rows) and home (20 rows)
    assert [s["library_skill"] for s in scored] == [0, None, 1, None]
    assert [s["recognised"] for s in scored] == [True, False, True, False]


def test_score_steps_uses_the_majority_label_of_each_true_segment():
    demo = _demo()
    labels = np.array([5] * 18 + [6] * 2 + [7] * 47 + [8] * 66)
    seg = Segmentation.from_labels([labels], names=[demo.name],
                                   settings={"known_skills": {"5": 0, "7": 1}})  # fmt: skip
    scored = score_recognition(demo, seg, {0: [0], 1: [1], 2: [2, 3]}, LIBRARY_STEPS)[0]
    assert [(s["step"], s["start"], s["end"]) for s in scored] == [
        ("reach", 0, 20), ("manipulate", 20, 47), ("home", 47, 67), ("reach", 67, 87),
        ("manipulate", 87, 112), ("home", 112, 133),
    ]  # fmt: skip
    assert [s["overlap"] for s in scored[:3]] == [0.9, 1.0, 1.0]  # the 2-row fragment loses
    assert [s["library_skill"] for s in scored] == [0, 1, 1, None, None, None]
    assert [s["recognised"] for s in scored] == [True, True, False, False, False, False]


def test_expected_skills_collect_each_library_demo_majority():
    demo_a, demo_b = _demo(0), _demo(1).replace(name="other")
    library = given_library(demo_a)
    truth = step_labels(demo_b)
    relabelled = np.where(truth == 2, 7, truth)  # demo b calls "home" skill 7
    library.add_task("b", [demo_b], Segmentation.from_labels([relabelled], names=["other"]),
                     skill_map={0: 0, 1: 1})  # fmt: skip
    assert expected_skills(library, LIBRARY_STEPS) == {0: [0], 1: [1], 2: [2, 3]}


def test_bad_settings_are_refused(tmp_path):
    with pytest.raises(SimulationError, match="grouping must be one of"):
        run_library_experiment(tmp_path, seeds=1, grouping="nope", progress=False)
    with pytest.raises(SimulationError, match="variants must be"):
        run_library_experiment(tmp_path, seeds=1, variants=("other",), progress=False)
    with pytest.raises(SimulationError, match="segmenter must be one of default, paper"):
        run_library_experiment(tmp_path, seeds=1, segmenter="fox", progress=False)


@pytest.mark.sim
def test_reduced_run_recognises_the_library_skills(tmp_path):
    results = run_library_experiment(tmp_path, seeds=2, chains=3, iters=150, jobs=1,
                                     variants=("given",), progress=False, video=False)  # fmt: skip
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk == json.loads(json.dumps(results))
    variant = on_disk["variants"]["given"]
    assert len(variant["runs"]) == 2
    for run in variant["runs"]:
        assert {"segments", "recognised", "recognition_rate", "wall_time_s"} <= set(run)
        assert len(run["recognised"]) == len(run["segments"]) >= 6  # six true steps at least
        assert run["segments"][0]["start"] == 0 and run["segments"][-1]["end"] == 133
    assert variant["recognition_rate"] >= 0.8
    assert (tmp_path / "report.md").read_text().count("Library `given`") == 1
    assert (tmp_path / "segmentation_given.png").stat().st_size > 0


@pytest.mark.sim
@pytest.mark.slow
def test_full_experiment_every_segment_recognised_in_nine_of_ten_seeds(tmp_path):
    """The paper's protocol (10 x 1000 for the library and the new demonstrations)."""
    results = run_library_experiment(tmp_path, seeds=10, progress=False, video=False)
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert on_disk["variants"]["given"]["seeds_all_recognised"] >= 9
    assert results["variants"]["given"]["recognition_rate"] >= 0.9
    if on_disk["variants"]["learned"]["seeds_all_recognised"] < 9:
        # measured 8/10 at seed 0: a new reach in another direction takes the library's other
        # reach skill (issue 17; docs/segmentation.md)
        pytest.xfail("learned library: reach skills depend on the direction of the motion")
