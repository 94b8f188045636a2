"""Experiment 3 (the whiteboard survey): scoring helpers and a reduced end-to-end run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from demoskill.demo import Demonstration
from demoskill.frames import DemoFrames, FrameAssignment, SegmentFrame
from demoskill.segment.result import Segmentation


def _demo(name: str, steps: list[tuple[str, float, float]], task: str = "whiteboard"):
    """A 10 Hz demonstration with the true task steps ``(name, start, end)`` in metadata."""
    end = steps[-1][2]
    times = np.arange(0.0, end, 0.1)
    return Demonstration(
        times=times,
        values=np.zeros((len(times), 1)),
        channels=("x",),
        name=name,
        metadata={
            "task": task,
            "task_steps": [{"name": n, "start": s, "end": e} for n, s, e in steps],
        },
    )


MAIN = [("reach", 0.0, 1.0), ("grasp_lift", 1.0, 2.0), ("draw", 2.0, 3.0)]
OVER = [("reach", 0.0, 1.0), ("grasp_lift", 1.0, 2.0), ("overhead", 2.0, 3.0)]


def _labels(*blocks: int) -> np.ndarray:
    return np.repeat(np.array(blocks), 10)


def test_merge_short_segments_gives_one_row_segments_to_their_neighbour():
    from demoskill.segment.result import merge_short_segments

    seg = Segmentation.from_labels(
        [np.array([4, 1, 1, 1, 2, 1, 1, 3]), np.array([0, 0, 0, 5, 5])], names=["a", "b"]
    )
    merged = merge_short_segments(seg)
    np.testing.assert_array_equal(merged.demos[0].labels, [1, 1, 1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(merged.demos[1].labels, [0, 0, 0, 5, 5])
    assert merged.settings["merged_short_segments"] == 3
    assert all(s.end - s.start >= 2 for i in range(2) for s in merged.segments(i))


def test_overhead_check_needs_a_unique_skill_and_recognised_shared_skills():
    from demoskill.experiments.whiteboard import overhead_check

    demos = [_demo("d1", MAIN), _demo("d2", MAIN), _demo("over", OVER, "whiteboard-overhead")]
    good = Segmentation.from_labels([_labels(0, 1, 2), _labels(0, 1, 2), _labels(0, 1, 3)])
    result = overhead_check(good, demos)
    assert result == {
        "overhead_skill": 3,
        "unique": True,
        "recognised": {"reach": True, "grasp_lift": True},
        "passed": True,
    }
    shared = Segmentation.from_labels([_labels(0, 1, 2), _labels(0, 1, 2), _labels(0, 1, 2)])
    assert overhead_check(shared, demos)["unique"] is False
    unrecognised = Segmentation.from_labels([_labels(0, 1, 2), _labels(0, 1, 2), _labels(4, 1, 3)])
    check = overhead_check(unrecognised, demos)
    assert check["unique"] and check["recognised"]["reach"] is False and not check["passed"]


def test_shared_skill_frames_lists_skills_told_apart_by_their_frames():
    from demoskill.experiments.whiteboard import shared_skill_frames

    def demo(frames):
        segs = [SegmentFrame(k, k + 1, skill, frame) for k, (skill, frame) in enumerate(frames)]
        return DemoFrames("d", tuple(segs))

    assignment = FrameAssignment(
        (
            demo([(0, "holder"), (1, "holder"), (0, "box_robot")]),
            demo([(0, "holder"), (1, None), (2, "robot")]),
        ),
        ("robot", "box_robot", "holder"),
        0.04,
    )
    assert shared_skill_frames(assignment) == {0: ["box_robot", "holder"]}


@pytest.mark.sim
@pytest.mark.slow
def test_reduced_experiment_writes_its_results(tmp_path):
    pytest.importorskip("mujoco")
    from demoskill.experiments.whiteboard import run_whiteboard

    results = run_whiteboard(
        tmp_path, n_random=2, chains=2, iters=150, jobs=2, progress=False, robust_runs=2
    )
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved == json.loads(json.dumps(results))
    assert saved["wall_time_s"] > 0
    assert [t["scene"] for t in saved["novel"]["records"]] == ["novel1", "novel2", "novel3"]
    assert saved["random"]["trials"] == 2 and len(saved["robustness"]) == 2
    assert saved["overhead_unique_runs"] == sum(r["passed"] for r in saved["robustness"])
    for record in saved["novel"]["records"]:  # the ink is what the check judged
        assert record["check"].get("n_ink", 0) == len(record["sensed"])
    for name, figure in saved["figures"].items():
        files = figure.values() if isinstance(figure, dict) else [figure]
        for file in files:
            assert (tmp_path / file).stat().st_size > 1000, name
    report = (tmp_path / "report.md").read_text()
    assert "Figure 6" in report and "(demonstrations.gif)" in report
    assert len(list((tmp_path / "demos").glob("*.npz"))) == 7
