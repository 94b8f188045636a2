"""The task-experiment protocol: the segmenter an experiment learns with, and its record."""

from __future__ import annotations

import pytest

from demoskill.exceptions import SimulationError
from demoskill.experiments.pickplace import PickPlaceExperiment, run_pick_place
from demoskill.experiments.runner import SEGMENTERS, ExperimentRun, make_segmenter
from demoskill.segment.estimator import BPARHMM
from synthetic_tasks import pick_place_task


def test_make_segmenter_names_the_three_settings():
    assert make_segmenter("default").get_params() == BPARHMM().get_params()
    assert make_segmenter("paper").get_params() == BPARHMM.paper().get_params()
    framed = make_segmenter("framed").get_params()
    assert framed == BPARHMM.framed().get_params()
    chosen = (framed["frames"], framed["prior_scale"], framed["s0_factor"])
    assert chosen == ("auto", "residual", 1.0)
    with pytest.raises(SimulationError, match="segmenter must be one of default, paper, "):
        make_segmenter("fox")


def test_bad_segmenter_is_refused_before_any_work(tmp_path):
    with pytest.raises(SimulationError, match=r"segmenter must be one of .* got 'fox'"):
        run_pick_place(tmp_path / "out", segmenter="fox")
    assert not (tmp_path / "out").exists()


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # 3 sweeps: short segments
@pytest.mark.parametrize("name", SEGMENTERS)
def test_a_task_experiment_learns_with_its_segmenter_and_records_it(name, tmp_path):
    demos, _ = pick_place_task(2, n_demos=3)
    experiment = PickPlaceExperiment(tmp_path, chains=2, iters=3, jobs=1, segmenter=name)
    learned = experiment.learn(demos, experiment.seed_streams(), bars=False)
    used = make_segmenter(name).set_params(n_chains=2, n_iter=3, equalize_speed="auto")
    assert learned.settings["segmenter"] == used.model_settings()
    settings = learned.segmentation.settings
    assert (settings["frames"] == []) == (name != "framed")
    assert settings["prior_scale"] == ("residual" if name == "framed" else "differences")
    assert settings["view"] == ("tabletop" if name == "tabletop" else "recorded")
    asked = experiment.settings()
    assert asked["segmenter"] == name
    command = ExperimentRun(experiment.name, tmp_path, asked, False).command
    assert f"--segmenter {name} --segmentation bparhmm --demos fixed" in command


def test_a_configured_segmenter_is_copied_and_recorded_as_custom(tmp_path):
    given = BPARHMM(order=2, prior_scale="residual", s0_factor=1.0)
    made = make_segmenter(given)
    assert made is not given
    assert made.get_params() == given.get_params()
    made.set_params(kappa=3.0)
    assert given.kappa == 25.0  # the caller's estimator is not changed
    experiment = PickPlaceExperiment(tmp_path, chains=2, iters=3, jobs=1, segmenter=given)
    experiment.check()
    assert experiment.settings()["segmenter"] == "custom"
    command = ExperimentRun(experiment.name, tmp_path, experiment.settings(), False).command
    assert "--segmenter" not in command  # no command-line form: said instead
    assert command.endswith("(with a BPARHMM configured in Python as the segmenter)")
    with pytest.raises(SimulationError, match="segmenter: kappa must be >= 0"):
        PickPlaceExperiment(tmp_path / "bad", segmenter=BPARHMM(kappa=-1.0)).check()


@pytest.mark.filterwarnings("ignore::demoskill.dmp.DMPWarning")  # 3 sweeps: short segments
def test_a_task_experiment_learns_with_a_configured_segmenter(tmp_path):
    demos, _ = pick_place_task(2, n_demos=3)
    given = BPARHMM(kappa=7.0, s0_factor=1.5)
    experiment = PickPlaceExperiment(tmp_path, chains=2, iters=3, jobs=1, segmenter=given)
    learned = experiment.learn(demos, experiment.seed_streams(), bars=False)
    recorded = learned.settings["segmenter"]
    assert (recorded["kappa"], recorded["s0_factor"]) == (7.0, 1.5)
    assert recorded["n_chains"] == 2 and recorded["n_iter"] == 3


def test_a_segmenter_that_is_neither_a_name_nor_a_bparhmm_is_refused(tmp_path):
    with pytest.raises(SimulationError, match=r"or a BPARHMM; got dict"):
        run_pick_place(tmp_path / "out", segmenter={"kappa": 7.0})
    assert not (tmp_path / "out").exists()
