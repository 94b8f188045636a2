"""Experiment 1 (pick and place): scoring helpers, and reduced runs asserting on results.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration
from demoskill.exceptions import SimulationError
from demoskill.experiments.pickplace import ORACLE_STEPS, run_pick_place
from demoskill.experiments.scoring import (
    estimated_boundaries,
    expected_frame,
    phase_frames,
    phase_index_of_rows,
    phase_skills,
    phase_waypoints,
    score_boundaries,
    step_boundaries,
    task_boundaries,
    truth_labels,
    truth_segmentation,
)
from demoskill.segment.result import Segmentation

#: The task's steps (as the simulated task declares them).
TASK_STEPS = (
    ("pick_red", ("reach_red", "descend_red", "grasp", "lift_red")),
    ("home", ("home_1",)),
    ("place_green", ("reach_green", "descend_green", "release", "lift_green")),
    ("home", ("home_2",)),
)
#: The frame each phase acts in (as the demonstrator records it).
PHASE_FRAMES = {
    "reach_red": "red_block", "descend_red": "red_block", "grasp": "red_block",
    "lift_red": "red_block", "home_1": "robot", "reach_green": "green_block",
    "descend_green": "green_block", "release": "green_block", "lift_green": "green_block",
    "home_2": "robot",
}  # fmt: skip

#: The demonstrator's phases at speed 1 (name, start, end), as its metadata records them.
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


def _metadata(phases=PHASES) -> dict:
    from demoskill.sim.motion import Phase
    from demoskill.sim.task import task_steps

    spans = [Phase(n, s, e, PHASE_FRAMES.get(n, "robot")) for n, s, e in phases]
    return {"phases": [p.to_dict() for p in spans], "task_steps": task_steps(spans, TASK_STEPS)}


def _demo(name: str = "d", phases=PHASES, rate: float = 10.0) -> Demonstration:
    end = phases[-1][2]
    times = np.arange(0.0, end + 1e-9, 1.0 / rate)
    return Demonstration(
        times=times, values=np.zeros((times.size, 1)), name=name, metadata=_metadata(phases)
    )


# -- scoring helpers (no simulator) -----------------------------------------------------------
def test_task_boundaries_are_where_the_task_steps_change():
    assert task_boundaries(PHASES, TASK_STEPS) == [4.7, 6.7, 11.2]
    assert step_boundaries(_demo()) == [4.7, 6.7, 11.2]
    assert task_boundaries(PHASES, ORACLE_STEPS) == [2.0, 4.7, 6.7, 8.7, 11.2]
    every_phase = task_boundaries(PHASES, ())
    assert every_phase == [end for _, _, end in PHASES[:-1]]


def test_phase_of_rows_follows_half_open_intervals():
    rows = phase_index_of_rows(np.array([0.0, 1.99, 2.0, 13.2, 20.0]), PHASES)
    assert rows.tolist() == [0, 0, 1, 9, 9]


def test_truth_labels_give_one_skill_per_step_and_share_the_returns():
    demo = _demo()
    labels = truth_labels(demo, ORACLE_STEPS)
    segments = [(s.start, s.end, s.skill) for s in Segmentation.from_labels([labels]).segments(0)]
    assert segments == [
        (0, 20, 0),
        (20, 47, 1),
        (47, 67, 2),
        (67, 87, 3),
        (87, 112, 4),
        (112, 133, 2),
    ]


def test_truth_labels_reject_demonstrations_without_phases():
    demo = Demonstration(times=[0.0, 0.1], values=[[0.0], [1.0]], name="plain")
    with pytest.raises(SimulationError, match="'plain' has no true phases"):
        truth_labels(demo, ORACLE_STEPS)
    odd = _demo(phases=[("wave", 0.0, 1.0)])
    with pytest.raises(SimulationError, match="phases \\['wave'\\]"):
        truth_labels(odd, ORACLE_STEPS)


def test_score_boundaries_uses_the_one_second_tolerance():
    times = np.arange(100) / 10.0
    labels = np.r_[[0] * 25, [1] * 40, [2] * 35]  # boundaries at 2.45 s and 6.45 s
    np.testing.assert_allclose(estimated_boundaries(labels, times), [2.45, 6.45])
    score = score_boundaries(labels, times, [2.0, 5.0, 6.0])
    assert score["recovered"] == [True, False, True]
    assert score["nearest_error_s"] == [0.45, 1.45, 0.45]
    assert not score["all_recovered"]
    assert score["extra"] == 0
    assert score_boundaries(labels, times, [2.0])["extra"] == 1
    assert score_boundaries(labels, times, [2.0], phase_ends=[2.0, 6.0])["extra"] == 0
    flat = score_boundaries(np.zeros(100, dtype=int), times, [2.0])
    assert flat["recovered"] == [False] and flat["nearest_error_s"] == [None]


def test_phase_skills_detects_a_phase_labelled_differently():
    demos = [_demo("a"), _demo("b")]
    truth = truth_segmentation(demos, ORACLE_STEPS)
    assert all(v["shared"] for v in phase_skills(truth, demos).values())
    labels = [truth.demos[0].labels, truth.demos[1].labels.copy()]
    labels[1][labels[1] == 0] = 7  # demo b reaches with another skill
    other = Segmentation.from_labels(labels, names=["a", "b"])
    table = phase_skills(other, demos)
    assert table["reach_red"] == {"skills": [0, 7], "shared": False}
    assert table["home_2"]["shared"]


def _waypoint_demo() -> Demonstration:
    """A demonstration that rests at each phase's end point for the whole phase."""
    goals = {
        "reach_red": [0.5, 0.2, 0.2], "descend_red": [0.5, 0.2, 0.1], "grasp": [0.5, 0.2, 0.1],
        "lift_red": [0.5, 0.2, 0.2], "home_1": [0.3, 0.0, 0.4], "reach_green": [0.5, -0.2, 0.2],
        "descend_green": [0.5, -0.2, 0.12], "release": [0.5, -0.2, 0.12],
        "lift_green": [0.5, -0.2, 0.2], "home_2": [0.3, 0.0, 0.4],
    }  # fmt: skip
    times = np.arange(0.0, 13.2 + 1e-9, 0.1)
    rows = phase_index_of_rows(np.maximum(times - 1e-6, 0.0), PHASES)  # (start, end]
    positions = np.array([goals[PHASES[r][0]] for r in rows])
    positions[times < 0.05] = goals["home_1"]  # starts at home
    values = np.column_stack([positions, np.tile([0.0, 0.0, 0.0, 1.0, 0.0], (times.size, 1))])
    return Demonstration(times, values, CARTESIAN_CHANNELS, name="w", metadata=_metadata())


def test_expected_frame_is_the_nearer_goal_of_the_phase_a_segment_stops_in():
    demo = _waypoint_demo()
    points = phase_waypoints(demo)
    assert [name for name, _ in points] == ["start", *[name for name, _, _ in PHASES]]
    np.testing.assert_allclose(points[0][1], [0.3, 0.0, 0.4])
    np.testing.assert_allclose(dict(points)["lift_red"], [0.5, 0.2, 0.2])

    assert phase_frames(demo) == PHASE_FRAMES

    def judge(t, p):
        return expected_frame(t, p, PHASES, points, PHASE_FRAMES)

    assert judge(1.9, [0.5, 0.2, 0.19]) == ("reach_red", "red_block")  # a little early
    assert judge(2.1, [0.5, 0.2, 0.195]) == ("reach_red", "red_block")  # a little late
    assert judge(2.9, [0.5, 0.2, 0.105]) == ("descend_red", "red_block")
    assert judge(0.2, [0.31, 0.0, 0.39]) == ("start", "robot")  # has not left home
    assert judge(5.3, [0.45, 0.15, 0.25]) == ("lift_red", "red_block")  # just left the block
    assert judge(6.2, [0.33, 0.02, 0.37]) == ("home_1", "robot")  # nearly home
    assert judge(12.0, [0.45, -0.15, 0.25]) == ("lift_green", "green_block")
    assert judge(20.0, [0.3, 0.0, 0.4]) == ("home_2", "robot")  # past the last phase


def test_bad_settings_are_reported_before_any_work(tmp_path):
    with pytest.raises(SimulationError, match="segmentation must be one of bparhmm, truth"):
        run_pick_place(tmp_path, segmentation="guess", jobs=1)
    with pytest.raises(SimulationError, match="n_random must be an integer >= 0"):
        run_pick_place(tmp_path, n_random=-1)
    with pytest.raises(SimulationError, match="demos must be one of fixed, any; got 'left'"):
        run_pick_place(tmp_path, demos="left")
    assert not any(tmp_path.iterdir())


def test_demonstrations_in_any_arrangement_are_drawn_from_their_own_stream():
    """``demos="any"``: 4 arrangements drawn like the random novel scenes (not all with the
    red block on the left, none of the fixed set's), the 5th the 1st at 1.5x speed; the same
    seed gives the same set, and the sampler's and random scenes' streams do not change."""
    from demoskill.experiments.pickplace import PickPlaceExperiment
    from demoskill.sim.blocks import MIN_SEPARATION
    from demoskill.sim.pickplace import PickPlace
    from demoskill.sim.scene import TABLE_REGION

    task = PickPlace()
    fixed_layouts = {tuple(c.placements.values()) for c in task.demonstration_configurations()}
    (x0, x1), (y0, y1) = TABLE_REGION

    def configs(seed, demos="any"):
        experiment = PickPlaceExperiment("unused", seed=seed, demos=demos)
        return experiment.demonstration_configurations(task, experiment.seed_streams())

    sets = [configs(seed) for seed in range(6)]
    assert sets[0] == configs(0)
    assert configs(0, "fixed") == task.demonstration_configurations()
    red_left = []
    for drawn in sets:
        assert [c.name for c in drawn] == [f"demo{i}" for i in range(1, 6)]
        assert [c.speed for c in drawn] == [1.0, 1.0, 1.0, 1.0, 1.5]
        assert drawn[4].placements == drawn[0].placements
        assert not {tuple(c.placements.values()) for c in drawn} & fixed_layouts
        for c in drawn:
            assert task.configuration(c.placements, c.speed, c.name) == c  # the task's layout
            for x, y in (c["red_block"], c["green_block"]):
                assert x0 <= x <= x1 and y0 <= y <= y1
            assert np.linalg.norm(c["red_block"] - c["green_block"]) >= MIN_SEPARATION
        red_left += [c["red_block"][1] > c["green_block"][1] for c in drawn[:4]]
    assert 0 < sum(red_left) < len(red_left)
    assert sets[0][0] != sets[1][0]
    # the streams of the sampler and of the random novel scenes are those of demos="fixed"
    a = PickPlaceExperiment("unused", seed=3, demos="any").seed_streams()
    b = PickPlaceExperiment("unused", seed=3).seed_streams()
    for stream in ("learn", "scenes"):
        assert a[stream].generate_state(4).tolist() == b[stream].generate_state(4).tolist()
    assert task.random_configurations(3, a["scenes"]) == task.random_configurations(3, b["scenes"])


@pytest.mark.sim
def test_the_demonstrator_does_the_task_in_the_faster_drawn_demonstration():
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    slow, fast = (task.random_demonstration_configurations(0)[i] for i in (0, 4))
    recording = task.record_demonstration(fast)  # raises if the demonstrator fails
    assert recording.run.success
    demo = task.demonstration(recording)
    assert demo.metadata["speed"] == 1.5
    assert demo.duration == pytest.approx(13.2 / 1.5, abs=0.01)  # 13.2 s at speed 1
    assert demo.scene == task.scene(slow)


def test_cli_passes_its_options_through(monkeypatch, tmp_path, capsys):
    import demoskill.experiments.pickplace as pickplace
    from demoskill.cli import main

    seen = {}

    def fake(out_dir, **kwargs):
        seen.update(out_dir=out_dir, **kwargs)
        return {"success_rate": 1.0, "random_successes": 3, "random_trials": 3, "wall_time_s": 1}

    monkeypatch.setattr(pickplace, "run_pick_place", fake)
    argv = ["experiment", "pick-place", "--out", str(tmp_path), "--random", "3", "--seed", "5"]
    assert main([*argv, "--chains", "2", "--iters", "7", "--jobs", "1", "--quiet"]) == 0
    assert seen == {
        "out_dir": str(tmp_path),
        "n_random": 3,
        "seed": 5,
        "chains": 2,
        "iters": 7,
        "jobs": 1,
        "segmentation": "bparhmm",
        "demos": "fixed",
        "segmenter": "default",
        "progress": False,
        "video": True,
    }
    assert capsys.readouterr().out == ""
    assert main([*argv, "--demos", "any", "--segmenter", "paper", "--quiet"]) == 0
    assert (seen["demos"], seen["segmenter"]) == ("any", "paper")
    with pytest.raises(SystemExit):
        main(["experiment", "pick-place", "--out", str(tmp_path), "--random", "-2"])


# -- the reduced experiment (simulator) -------------------------------------------------------
#: The frames of the oracle's six segments: reach and pick (red), home, reach and place (green),
#: home.
ORACLE_FRAMES = ["red_block", "red_block", "robot", "green_block", "green_block", "robot"]


@pytest.fixture(scope="module")
def truth_run(tmp_path_factory):
    """The oracle experiment with 2 random scenes, run once for the tests below."""
    out = tmp_path_factory.mktemp("pick_place_truth")
    results = run_pick_place(
        out, n_random=2, seed=3, segmentation="truth", jobs=2, progress=False, video=False
    )
    return out, results


@pytest.mark.sim
def test_truth_run_writes_results_json(truth_run):
    out, results = truth_run
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk == json.loads(json.dumps(results))
    assert on_disk["experiment"] == "pick-place" and on_disk["segmentation_method"] == "truth"
    assert (on_disk["settings"]["demos"], on_disk["settings"]["segmenter"]) == ("fixed", "default")
    assert on_disk["segmenter_settings"] is None  # the oracle segmentation is given
    assert [d["name"] for d in on_disk["demos"]] == [f"demo{i}" for i in range(1, 6)]
    assert on_disk["demos"][4]["config"]["speed"] == 1.5
    assert on_disk["segments_per_demo"] == [6, 6, 6, 6, 6]
    assert on_disk["skills"] == [0, 1, 2, 3, 4]
    assert on_disk["demos_with_boundaries_within_1s"] == 5
    assert on_disk["random"]["trials"] == 2 and on_disk["wall_time_s"] > 0
    # the raw recordings the task was learned from are kept, at the control rate
    from demoskill.io import load_demonstrations

    saved = load_demonstrations(out / "demos")
    assert [d.name for d in saved] == [f"demo{i}" for i in range(1, 6)]
    assert saved[0].rate == pytest.approx(100.0)


@pytest.mark.sim
def test_truth_run_finds_the_meaningful_frames_and_solves_the_novel_scenes(truth_run):
    _, results = truth_run
    frames = {(r["demo"], r["segment"]): r["frame"] for r in results["frames"]}
    for demo in (f"demo{i}" for i in range(1, 6)):
        assert [frames[(demo, j)] for j in range(6)] == ORACLE_FRAMES
    assert results["frames_wrong"] == 0 and results["frames_missing"] == 0
    novel = results["novel"]["records"]
    assert [t["scene"] for t in novel] == [f"novel{i}" for i in range(1, 6)]
    assert [t["success"] for t in novel] == [True] * 5, novel
    for trial in novel:
        assert trial["reason"] == "ok" and trial["frames"] == ORACLE_FRAMES
        offset = trial["check"]["offsets"]["red_block"]
        assert max(abs(v) for v in offset[:2]) < 0.035  # inside the green footprint
    assert results["random"]["success_rate"] == np.mean(
        [t["success"] for t in results["random"]["records"]]
    )


@pytest.mark.sim
def test_truth_run_writes_the_report_and_figures(truth_run):
    out, results = truth_run
    report = (out / "report.md").read_text()
    assert "oracle ablation" in report and "## Timings" in report
    assert "Demonstrations: the fixed set (`--demos fixed`)" in report
    assert "| segmenter | default (not used: the segmentation was given) |" in report
    for name in ["segmentation.png", "configurations.png", "figure4_novel5.png"]:
        assert (out / name).stat().st_size > 10_000
        assert f"({name})" in report
    assert ".gif" not in report and not list(out.glob("*.mp4"))  # asked for no videos
    assert set(results["timings_s"]) >= {"demonstrate", "learn", "replay and execute"}


@pytest.mark.sim
def test_trial_results_do_not_depend_on_the_number_of_jobs(truth_run):
    from demoskill.experiments.runner import run_trials
    from demoskill.sim.pickplace import PickPlace
    from demoskill.task import Task

    out, results = truth_run
    learned = Task.load(out / "task")  # the task the run saved and its workers replayed
    task = PickPlace()
    again = run_trials(task, learned, task.novel_configurations()[:1], jobs=1)  # run: jobs=2
    assert again[0]["success"] == results["novel"]["records"][0]["success"]
    assert again[0]["check"] == results["novel"]["records"][0]["check"]


@pytest.mark.sim
def test_replay_command_writes_a_video_of_the_task_in_a_new_scene(truth_run, tmp_path, capsys):
    from demoskill.cli import main
    from demoskill.library import SkillLibrary
    from demoskill.sim.pickplace import PickPlace
    from demoskill.task import Task
    from demoskill.viz.video import read_video

    out, _ = truth_run
    SkillLibrary.open(tmp_path / "lib").add(Task.load(out / "task"))
    task = PickPlace()
    scene = task.scene(task.arrangement([(0.5, 0.15), (0.42, -0.12)]))
    scene.save(tmp_path / "scene.json")
    argv = ["replay", "--library", str(tmp_path / "lib"), "--scene", str(tmp_path / "scene.json")]
    assert main([*argv, "--video", str(tmp_path / "replay.mp4")]) == 0
    assert "simulated: success (ok)" in capsys.readouterr().out
    frames = read_video(tmp_path / "replay.mp4")
    assert len(frames) > 50 and frames.shape[1:] == (240, 320, 3)
    assert main([*argv, "--video", str(tmp_path / "replay.avi")]) == 2  # refused before work
    assert "cannot write a video as '.avi'" in capsys.readouterr().err


@pytest.mark.sim
@pytest.mark.slow
def test_reduced_bparhmm_experiment(tmp_path):
    results = run_pick_place(tmp_path, n_random=5, seed=0, chains=4, iters=500, progress=False)
    assert results["segmentation_method"] == "bparhmm" and len(results["chains"]) == 4
    report = (tmp_path / "report.md").read_text()
    for video in ("demonstrations", "replay_novel1"):
        assert f"({video}.gif)" in report and f"({video}.mp4)" in report
    from demoskill.viz.video import read_video

    frames = read_video(tmp_path / "replay_novel1.mp4")
    assert frames.shape[1:] == (240, 320, 3) and len(frames) > 50
    assert results["demos_with_boundaries_within_1s"] >= 4, results["boundaries"]
    assert results["frames_wrong"] == 0, results["frames"]
    assert results["novel"]["success_rate"] >= 0.8, results["novel"]
