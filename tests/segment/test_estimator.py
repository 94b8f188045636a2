"""BPARHMM: labels per input row, compact skill ids, determinism across jobs, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _switching import switching_demos

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError, NotFittedError
from demoskill.segment import BPARHMM, Segmentation
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.estimator import labels_from_modes


def _demos(rng: np.random.Generator) -> list[np.ndarray]:
    return switching_demos(rng, n=3, T=60, period=15)


def test_labels_copy_the_first_ar_step_and_are_compact() -> None:
    arrays = [np.zeros((6, 1)), np.zeros((5, 1))]
    data = make_ar_data(arrays, 2)
    modes = [np.array([7, 7, 3, 3]), np.array([9, 3, 7])]
    labels = labels_from_modes(modes, data)
    np.testing.assert_array_equal(labels[0], [0, 0, 0, 0, 1, 1])
    np.testing.assert_array_equal(labels[1], [2, 2, 2, 1, 0])


def test_fit_returns_one_label_per_row(rng: np.random.Generator) -> None:
    arrays = _demos(rng)
    demos = [
        Demonstration(times=np.arange(len(a)) * 0.1, values=a, channels=("a", "b"), name=f"d{i}")
        for i, a in enumerate(arrays)
    ]
    model = BPARHMM(n_chains=2, n_iter=15, random_state=4, order=2)
    assert model.fit(demos) is model
    seg = model.segmentation_
    assert isinstance(seg, Segmentation)
    assert [d.name for d in seg.demos] == ["d0", "d1", "d2"]
    for d, a in zip(seg.demos, arrays, strict=True):
        assert d.labels.shape == (len(a),)
        assert d.labels[0] == d.labels[1] == d.labels[2]  # the first r = 2 rows copy row 3
    first = [int(k) for d in seg.demos for k in d.labels]
    order = list(dict.fromkeys(first))
    assert order == list(range(len(order)))  # ids 0..K-1 by first appearance
    assert len(seg.chains) == 2 and 0 <= seg.best_chain < 2
    lps = [c.log_posterior for c in seg.chains]
    assert seg.best_chain == int(np.argmax(lps))
    # recorded after sweeps 10 and 15 (trace_every = 10, and the last)
    assert all(c.log_likelihood_trace.shape == (2,) for c in seg.chains)
    assert all(c.n_skills_trace.shape == (15,) for c in seg.chains)
    assert all(
        c.log_likelihood_trace[-1] == pytest.approx(c.log_likelihood, abs=1e-9) for c in seg.chains
    )
    other = model.segmentation(chain=1 - seg.best_chain)
    assert other.best_chain == seg.best_chain
    # channels a, b are no pose: every channel scaled as in the paper
    assert seg.settings["normalize"] == "paper" and seg.settings["order"] == 2


def test_same_seed_same_result_for_any_jobs(rng: np.random.Generator, tmp_path: Path) -> None:
    arrays = _demos(rng)
    a = BPARHMM(n_chains=3, n_iter=8, random_state=21, n_jobs=1).fit_predict(arrays)
    calls = []
    b = BPARHMM(
        n_chains=3,
        n_iter=8,
        random_state=21,
        n_jobs=2,
        progress=lambda d, t: calls.append((d, t)),
    ).fit_predict(arrays)
    assert [c.seed for c in a.chains] == [c.seed for c in b.chains]
    for ca, cb in zip(a.chains, b.chains, strict=True):
        np.testing.assert_array_equal(ca.log_likelihood_trace, cb.log_likelihood_trace)
    for da, db in zip(a.demos, b.demos, strict=True):
        np.testing.assert_array_equal(da.labels, db.labels)
    assert calls and calls[-1] == (24, 24)
    c = BPARHMM(n_chains=3, n_iter=8, random_state=22).fit_predict(arrays)
    assert [x.seed for x in c.chains] != [x.seed for x in a.chains]
    path = tmp_path / "seg.json"
    a.save(path)
    loaded = Segmentation.load(path)
    np.testing.assert_array_equal(loaded.demos[0].labels, a.demos[0].labels)


def test_bad_input_is_a_clear_error(rng: np.random.Generator) -> None:
    arrays = _demos(rng)
    with pytest.raises(NotFittedError):
        BPARHMM().segmentation()
    with pytest.raises(DemoskillError, match="known_skills must be a KnownSkills"):
        BPARHMM(n_chains=1, n_iter=1, known_skills=object()).fit(arrays)
    with pytest.raises(DemoskillError, match="n_chains must be a positive integer"):
        BPARHMM(n_chains=0).fit(arrays)
    with pytest.raises(DemoskillError, match="n_jobs must be a positive integer"):
        BPARHMM(n_jobs=0).fit(arrays)
    with pytest.raises(DemoskillError, match="equalize_speed must be"):
        BPARHMM(equalize_speed="sometimes").fit(arrays)
    with pytest.raises(DemoskillError, match="demos\\[1\\]"):
        BPARHMM(n_chains=1, n_iter=1, normalize=False).fit([arrays[0], arrays[1][:, :1]])
    with pytest.raises(DemoskillError, match="kappa"):
        BPARHMM(n_chains=1, n_iter=1, kappa=-3.0).fit(arrays)
    with pytest.raises(DemoskillError, match="no demonstrations"):
        BPARHMM(n_chains=1, n_iter=1).fit([])


@pytest.mark.slow
def test_mocap6_paper_protocol(mocap6_dir: Path) -> None:
    """10 chains x 1000 sweeps, best chain: Hamming distance <= 0.30 to the human labels."""
    from demoskill.segment.metrics import hamming_distance

    names = [n.strip() for n in (mocap6_dir / "labels" / "sequence-order.txt").read_text().split()]
    demos = [np.loadtxt(mocap6_dir / "demos" / f"{n}.dat") for n in names]
    truth = [np.loadtxt(mocap6_dir / "labels" / f"{n}.dat").astype(int) for n in names]
    seg = BPARHMM(n_chains=10, n_iter=1000, random_state=0, n_jobs=2).fit_predict(demos)
    assert hamming_distance(truth, seg.labels) <= 0.30


def test_a_quaternion_sign_flip_is_not_a_jump(rng: np.random.Generator) -> None:
    """q and -q are one orientation: flipping half a demonstration changes nothing."""
    from demoskill.demo import CARTESIAN_CHANNELS

    def demo(flip: bool) -> Demonstration:
        s = np.linspace(0, 1, 40)
        q = np.column_stack([np.zeros((40, 2)), np.sin(0.2 * s), np.cos(0.2 * s)])
        if flip:
            q[20:] *= -1
        pos = np.column_stack([0.3 + 0.2 * s, 0.1 * s, 0.4 - 0.1 * s**2])
        values = np.column_stack([pos, q, (s > 0.5).astype(float)])
        return Demonstration(s * 4, values, CARTESIAN_CHANNELS, name="d")

    fits = []
    for flip in (False, True):
        model = BPARHMM(n_chains=1, n_iter=3, random_state=1, equalize_speed=True)
        model.fit([demo(False), demo(flip)])
        fits.append(model)
    np.testing.assert_allclose(fits[0].data_.Y, fits[1].data_.Y, atol=1e-12)
    assert fits[1].speed_warp_.n_resampled == fits[0].speed_warp_.n_resampled


def test_equalize_speed_with_known_skills_is_refused(rng: np.random.Generator) -> None:
    from demoskill.segment.known import KnownSkills

    z = np.zeros((1, 2, 2))
    known = KnownSkills(np.array([0]), z, z, z, np.ones(1), np.array([1]), 1, ("a", "b"))
    demos = [Demonstration(np.arange(20) * 0.1, rng.normal(size=(20, 2)), ("a", "b"), name="d")]
    with pytest.raises(DemoskillError, match="equalize_speed cannot be combined with known"):
        BPARHMM(n_chains=1, n_iter=1, known_skills=known, equalize_speed=True).fit(demos)


def test_auto_speed_equalisation_follows_the_speed_ratio(rng: np.random.Generator) -> None:
    """The same movement at 1x and 2x speed is equalised; at 1x and 1.1x it is not."""
    from demoskill.segment.speed import SPEED_RATIO

    def reach(speed: float) -> np.ndarray:
        t = np.arange(0.0, 4.0 / speed, 0.1)
        s = 0.5 - 0.5 * np.cos(np.pi * t * speed / 4.0)
        return np.column_stack([s, 0.5 * s**2]) + 1e-3 * rng.standard_normal((t.size, 2))

    for fast, expected in ((2.0, True), (1.1, False)):
        model = BPARHMM(n_chains=1, n_iter=2, random_state=0, equalize_speed="auto")
        model.fit([reach(1.0), reach(1.0), reach(fast)])
        assert model.equalized_speed_ is expected
        assert (model.speed_ratio_ >= SPEED_RATIO) is expected
        assert model.segmentation_.settings["equalize_speed"] is expected
        assert (model.speed_warp_ is not None) is expected


def test_noise_scales_same_result_for_any_jobs_and_recorded(rng: np.random.Generator) -> None:
    """With a noise scale per demo: the same seed gives the same labels and scales for any
    number of workers, the scales' product is 1 (no library) and the segmentation records
    them by demo."""
    arrays = _demos(rng)
    kw = dict(n_chains=2, n_iter=15, random_state=5, noise_scales=True)
    a = BPARHMM(n_jobs=1, **kw).fit(arrays)
    b = BPARHMM(n_jobs=2, **kw).fit(arrays)
    np.testing.assert_array_equal(a.noise_scales_, b.noise_scales_)
    for da, db in zip(a.segmentation_.demos, b.segmentation_.demos, strict=True):
        np.testing.assert_array_equal(da.labels, db.labels)
    assert np.prod(a.noise_scales_) == pytest.approx(1.0, rel=1e-9)
    assert not np.allclose(a.noise_scales_, 1.0)  # they were sampled
    recorded = a.segmentation_.settings["demo_noise_scales"]
    assert recorded == pytest.approx(list(a.noise_scales_))
    assert BPARHMM(n_chains=1, n_iter=2, random_state=5).fit(arrays).noise_scales_ is None


def test_n_jobs_defaults_to_the_cpus_and_never_exceeds_the_chains(
    rng: np.random.Generator,
) -> None:
    import os

    arrays = _demos(rng)
    assert BPARHMM(n_chains=1, n_iter=1).fit(arrays).n_jobs_ == 1
    model = BPARHMM(n_chains=8, n_iter=1).fit(arrays)
    assert model.n_jobs_ == min(8, os.cpu_count() or 1)


def test_paper_preset_runs_the_fox_toolbox_settings(rng: np.random.Generator) -> None:
    """``BPARHMM.paper()``: the Fox toolbox column of the reference (S0 = 0.75 (nu0 - D - 1)
    cov(dy), K = 0.1 I, kappa ~ Gamma(100, 1), c fixed at 1, best chain by likelihood)."""
    model = BPARHMM.paper(n_chains=2, n_iter=5, random_state=0)
    assert (model.prior_scale, model.s0_factor) == ("differences", 0.75)
    assert model.kappa_prior == (100.0, 1.0) and model.alpha_prior == (1.0, 1.0)
    assert model.gamma_prior == (0.1, 1.0) and "c" not in model.sample_hyper and model.c == 1.0
    assert (model.select, model.normalize, model.frames) == ("likelihood", "paper", "none")
    arrays = _demos(rng)
    seg = model.fit_predict(arrays)
    D = arrays[0].shape[1]
    normalised = [model.normalizer_.transform(a) for a in arrays]
    cov = np.cov(np.concatenate([np.diff(a, axis=0) for a in normalised]), rowvar=False, bias=True)
    np.testing.assert_allclose(model.prior_.S0, 0.75 * cov, rtol=1e-4)
    np.testing.assert_allclose(model.prior_.K, 0.1 * np.eye(D))
    assert seg.best_chain == int(np.argmax(model.final_log_likelihoods_))
    assert seg.settings["select"] == "likelihood" and seg.settings["prior_scale"] == "differences"
    assert BPARHMM.paper(s0_factor=2.0).s0_factor == 2.0


def test_settings_follow_scikit_learn_get_params_and_set_params(rng: np.random.Generator) -> None:
    """``get_params`` holds every constructor setting, unchanged; a new estimator from it (what
    ``sklearn.base.clone`` makes) has the same settings and leaves the original as it is;
    ``set_params`` refuses a name that is no setting."""
    import inspect

    from sklearn.base import clone

    model = BPARHMM.paper(n_chains=3, n_iter=4, random_state=2, frames=["red"])
    params = model.get_params()
    assert list(params) == [p for p in inspect.signature(BPARHMM).parameters]
    assert params["frames"] == ["red"] and params["kappa_prior"] == (100.0, 1.0)
    copy = clone(model)
    assert copy is not model and copy.get_params() == params
    assert copy.set_params(n_iter=9, random_state=None) is copy
    assert (copy.n_iter, model.n_iter, model.random_state) == (9, 4, 2)
    with pytest.raises(DemoskillError, match="no setting\\(s\\) chains; its settings: n_chains"):
        model.set_params(chains=2)
    copy.set_params(frames="none", n_jobs=1).fit(_demos(rng))
    assert hasattr(copy, "segmentation_") and not hasattr(model, "segmentation_")
    assert model.frames == ["red"]


def test_model_settings_are_json_and_rebuild_the_estimator() -> None:
    import json

    from demoskill.segment.mniw import MNIWPrior

    settings = BPARHMM(n_chains=2, frames="none", progress=True, n_jobs=1).model_settings()
    assert not {"random_state", "n_jobs", "progress", "client", "known_skills"} & set(settings)
    assert settings["frames"] == "none" and settings["n_chains"] == 2
    assert settings["sample_hyper"] == ["gamma", "alpha", "kappa", "c"]
    again = json.loads(json.dumps(settings))
    assert BPARHMM(**again).model_settings() == settings
    prior = MNIWPrior(M=np.zeros((2, 2)), K=np.eye(2), nu0=4.0, S0=2 * np.eye(2))
    written = BPARHMM(prior=prior).model_settings()["prior"]
    assert written == {"M": [[0.0, 0.0], [0.0, 0.0]], "K": [[1.0, 0.0], [0.0, 1.0]],
                       "nu0": 4.0, "S0": [[2.0, 0.0], [0.0, 2.0]]}  # fmt: skip
