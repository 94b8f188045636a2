"""The stacking experiment: a reduced run asserting on results.json and the report."""

from __future__ import annotations

import json

import pytest

from demoskill.exceptions import SimulationError
from demoskill.experiments.stack import run_stack


def test_bad_settings_are_refused_before_any_work(tmp_path):
    with pytest.raises(SimulationError, match="n_random must be an integer >= 0"):
        run_stack(tmp_path / "out", n_random=-1)
    assert not (tmp_path / "out").exists()


@pytest.mark.sim
@pytest.mark.slow
def test_reduced_stack_experiment_writes_its_results(tmp_path):
    pytest.importorskip("mujoco")
    results = run_stack(tmp_path, n_random=2, chains=2, iters=200, jobs=2, progress=False)
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved == json.loads(json.dumps(results))
    assert [t["scene"] for t in saved["novel"]["records"]] == [f"novel{i}" for i in range(1, 6)]
    assert saved["random"]["trials"] == 2
    assert len(saved["phase_skills"]) == 20  # every phase of the demonstrator is scored
    assert {r["expected_frame"] for r in saved["frames"]} <= {
        "red_block", "green_block", "blue_block", "robot",
    }  # fmt: skip
    for video in ("demonstrations", "replay_novel1"):
        assert (tmp_path / f"{video}.mp4").stat().st_size > 1000
    assert "(demonstrations.gif)" in (tmp_path / "report.md").read_text()
