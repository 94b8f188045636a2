"""Reference frames of skills: the data in every frame, per-skill likelihoods and statistics
in their own frame, the frame Gibbs step, the estimator's frames, arrangement invariance."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy import stats
from scipy.spatial.transform import Rotation

from demoskill.demo import Demonstration, ObjectPose, Scene
from demoskill.exceptions import DemoskillError, SegmentationError
from demoskill.frames import ROBOT_FRAME
from demoskill.preprocess import DifferenceNormalizer
from demoskill.segment import BPARHMM
from demoskill.segment.ardata import make_ar_data
from demoskill.segment.framed import (
    ROBOT_FRAME as SEGMENT_ROBOT_FRAME,
)
from demoskill.segment.framed import (
    common_objects,
    frame_transforms,
    framed_ar_data,
    own_frame_stats,
    sample_frames,
    skill_log_likelihoods,
)
from demoskill.segment.metrics import hamming_distance
from demoskill.segment.mniw import (
    MNIWPrior,
    SufficientStats,
    log_marginal_likelihood,
)
from demoskill.segment.sampler import SamplerSettings
from demoskill.segment.state import ChainState

CHANNELS = ("x", "y", "z")


def _arrays(rng: np.random.Generator) -> list[np.ndarray]:
    return [rng.standard_normal((12, 4)), rng.standard_normal((9, 4))]


def _origins_rotations(rng: np.random.Generator):
    origins = np.zeros((2, 2, 4))
    origins[1, :, :3] = rng.standard_normal((2, 3))
    rotations = np.tile(np.eye(4), (2, 2, 1, 1))
    for i in range(2):
        rotations[1, i, :3, :3] = Rotation.random(random_state=i).as_matrix()
    return origins, rotations


def test_robot_frame_names_agree() -> None:
    assert SEGMENT_ROBOT_FRAME == ROBOT_FRAME


def test_every_view_is_the_data_moved_into_its_frame(rng: np.random.Generator) -> None:
    arrays = _arrays(rng)
    origins, rotations = _origins_rotations(rng)
    data = framed_ar_data(arrays, 2, origins, ["robot", "obj"], rotations)
    assert data.n_frames == 2 and data.intercept and data.frame_names == ("robot", "obj")
    assert data.view(0) is data
    plain = make_ar_data(arrays, 2, intercept=True)
    np.testing.assert_array_equal(data.X, plain.X)
    np.testing.assert_array_equal(data.X[:, -1], 1.0)
    moved = [(a - origins[1, i]) @ rotations[1, i].T for i, a in enumerate(arrays)]
    expected = make_ar_data(moved, 2, intercept=True)
    np.testing.assert_allclose(data.view(1).Y, expected.Y, atol=1e-12)
    np.testing.assert_allclose(data.view(1).X, expected.X, atol=1e-12)


def test_bad_frames_are_clear_errors(rng: np.random.Generator) -> None:
    arrays = _arrays(rng)
    origins, rotations = _origins_rotations(rng)
    with pytest.raises(SegmentationError, match="shape"):
        framed_ar_data(arrays, 1, origins[:, :1], ["robot", "obj"])
    shifted = origins.copy()
    shifted[0, 0, 0] = 1.0
    with pytest.raises(SegmentationError, match="frame 0"):
        framed_ar_data(arrays, 1, shifted, ["robot", "obj"])
    squashed = rotations.copy()
    squashed[1, 0] *= 2.0
    with pytest.raises(SegmentationError, match="determinant"):
        framed_ar_data(arrays, 1, origins, ["robot", "obj"], squashed)


def _state(rng: np.random.Generator, data, frames) -> ChainState:
    K = len(frames)
    D, Dr = data.n_dims, data.n_regressors
    Sigma = np.stack([np.eye(D) * (0.5 + k) for k in range(K)])
    modes = [rng.integers(K, size=int(n)) for n in data.lengths]
    return ChainState(
        features=np.ones((data.n_demos, K), dtype=bool),
        modes=modes,
        A=rng.standard_normal((K, D, Dr)) * 0.3,
        Sigma=Sigma,
        eta=[np.ones((K, K)) for _ in range(data.n_demos)],
        gamma=1.0,
        alpha=1.0,
        kappa=1.0,
        c=1.0,
        frames=np.array(frames, dtype=np.int64),
    )


def test_likelihoods_and_statistics_use_each_skills_frame(rng: np.random.Generator) -> None:
    arrays = _arrays(rng)
    origins, rotations = _origins_rotations(rng)
    data = framed_ar_data(arrays, 1, origins, ["robot", "obj"], rotations)
    state = _state(rng, data, [1, 0, 1])
    log_lik = skill_log_likelihoods(state, data)
    Sxx, Syx, Syy, n = own_frame_stats(state, data)
    z = np.concatenate(state.modes)
    for k, f in enumerate(state.frames):
        view = data.view(int(f))
        resid = view.Y - view.X @ state.A[k].T
        expected = stats.multivariate_normal(np.zeros(data.n_dims), state.Sigma[k]).logpdf(resid)
        np.testing.assert_allclose(log_lik[:, k], expected, atol=1e-9)
        mine = SufficientStats.from_data(view.Y[z == k], view.X[z == k])
        np.testing.assert_allclose(Sxx[k], mine.Sxx, atol=1e-10)
        np.testing.assert_allclose(Syx[k], mine.Syx, atol=1e-10)
        np.testing.assert_allclose(Syy[k], mine.Syy, atol=1e-10)
        assert n[k] == mine.n


def test_frame_gibbs_step_draws_from_the_collapsed_conditional() -> None:
    """With the modes fixed, each skill's frame is drawn in proportion to the marginal
    likelihood of its steps seen from that frame (chi-square against the closed form)."""
    rng = np.random.default_rng(3)
    arrays = [np.cumsum(rng.standard_normal((8, 1)), axis=0) for _ in range(2)]
    origins = np.zeros((3, 2, 1))
    origins[1, :, 0] = [0.8, -0.5]
    origins[2, :, 0] = [-1.5, 2.0]
    data = framed_ar_data(arrays, 1, origins, ["robot", "a", "b"])
    prior = MNIWPrior([[0.0, 0.0]], np.diag([1.0, 0.5]), 3.0, [[1.0]])
    settings = SamplerSettings(prior=prior)
    state = _state(rng, data, [0, 0])
    z = np.concatenate(state.modes)
    expected = []
    for k in range(2):
        lml = []
        for f in range(3):
            view = data.view(f)
            lml.append(
                log_marginal_likelihood(
                    prior, SufficientStats.from_data(view.Y[z == k], view.X[z == k])
                )
            )
        p = np.exp(np.array(lml) - max(lml))
        expected.append(p / p.sum())
    counts = [Counter(), Counter()]
    n = 6000
    for _ in range(n):
        sample_frames(state, data, settings, rng)
        for k in range(2):
            counts[k][int(state.frames[k])] += 1
    for k in range(2):
        observed = np.array([counts[k][f] for f in range(3)])
        chi2 = np.sum((observed - n * expected[k]) ** 2 / (n * expected[k]))
        assert stats.chi2.sf(chi2, 2) > 0.001
    # and the statistics follow the drawn frames
    view = data.view(int(state.frames[1]))
    np.testing.assert_allclose(state.stats[0][1], view.X[z == 1].T @ view.X[z == 1], atol=1e-10)


# -- frames of demonstrations ------------------------------------------------------------------
def _reach_demo(
    start: np.ndarray, target: np.ndarray, rng: np.random.Generator, name: str, steps: int = 40
) -> Demonstration:
    """Reach from ``start`` to 0.1 above ``target`` and back: exponential approaches."""
    goal = target + np.array([0.0, 0.0, 0.1])
    rows = [start]
    for t in range(1, steps):
        aim = goal if t < steps // 2 else start
        rows.append(aim + 0.8 * (rows[-1] - aim) + 0.002 * rng.standard_normal(3))
    return Demonstration(
        times=np.arange(steps) * 0.1,
        values=np.array(rows),
        channels=CHANNELS,
        scene=Scene({"block": ObjectPose(target, np.array([0.0, 0.0, 0.0, 1.0]))}),
        name=name,
    )


def test_object_frames_see_the_same_reach_in_every_arrangement() -> None:
    rng = np.random.default_rng(0)
    start = np.array([0.3, 0.0, 0.4])
    demos = []
    for i, angle in enumerate((0.4, -0.7)):
        target = start + 0.3 * np.array([np.cos(angle), np.sin(angle), 0.0]) - [0, 0, 0.35]
        demos.append(_reach_demo(start, target, rng, f"d{i}"))
    names, origins, rotations = frame_transforms(demos, ["block"])
    assert names == ["robot", "block", "start>block"]
    np.testing.assert_allclose(np.abs(np.linalg.det(rotations)), 1.0)
    for i, demo in enumerate(demos):
        target = demo.scene.position("block")
        seen = (demo.values[:, :3] - origins[1, i, :3]) @ rotations[1, i, :3, :3].T
        from_start = (target - start) @ rotations[1, i, :3, :3].T
        assert from_start[1] == pytest.approx(0.0, abs=1e-12) and from_start[0] > 0
        np.testing.assert_allclose(seen[0], -from_start, atol=1e-12)  # the start, at -x
        np.testing.assert_allclose(origins[2, i, :3], start)
    # normalised coordinates: the map is the normalised image of the rigid one
    norm = DifferenceNormalizer().fit(demos)
    _, origins_n, rotations_n = frame_transforms(demos, ["block"], norm)
    raw = (demos[0].values[:, :3] - origins[1, 0, :3]) @ rotations[1, 0, :3, :3].T
    moved = (norm.transform(demos[0].values) - origins_n[1, 0]) @ rotations_n[1, 0].T
    np.testing.assert_allclose(moved[:, :3], raw / norm.scale_[:3], atol=1e-9)


def test_common_objects() -> None:
    rng = np.random.default_rng(1)
    demos = [_reach_demo(np.zeros(3), np.ones(3), rng, "a")]
    assert common_objects(demos) == ["block"]
    assert common_objects([np.zeros((3, 4))]) == []
    bare = Demonstration(times=np.arange(3.0), values=np.zeros((3, 2)), channels=("u", "v"))
    assert common_objects([bare]) == []


def _arranged_reaches(rng: np.random.Generator, n: int = 4) -> list[Demonstration]:
    start = np.array([0.3, 0.0, 0.4])
    out = []
    for i, angle in enumerate(np.linspace(-1.2, 1.2, n)):
        target = start + 0.3 * np.array([np.cos(angle), np.sin(angle), 0.0]) - [0, 0, 0.35]
        out.append(_reach_demo(start, target, rng, f"d{i}"))
    return out


def test_frames_share_a_reach_across_arrangements() -> None:
    """Reaches for one block placed around the start are one skill with frames and several
    without (an AR skill of positions is a direction of motion)."""
    rng = np.random.default_rng(2)
    demos = _arranged_reaches(rng)
    truth = [np.r_[np.zeros(20, int), np.ones(20, int)] for _ in demos]
    framed = BPARHMM.framed(n_chains=2, n_iter=120, random_state=1, s0_factor=2.5)
    framed = framed.fit_predict(demos)
    plain = BPARHMM(2, 120, 1, prior_scale="residual", s0_factor=2.5).fit_predict(demos)
    assert framed.settings["frames"] == ["robot", "block", "start>block"]
    assert set(framed.settings["skill_frames"]) == {str(k) for k in framed.skills}
    assert "skill_frames" not in plain.settings and plain.settings["frames"] == []
    assert hamming_distance(truth, framed.labels) <= 0.1
    assert framed.n_skills < plain.n_skills


def test_frames_setting_errors(rng: np.random.Generator) -> None:
    demos = _arranged_reaches(rng, 2)
    with pytest.raises(DemoskillError, match="frames"):
        BPARHMM(1, 1, frames="objects").fit(demos)
    with pytest.raises(DemoskillError, match="cup"):
        BPARHMM(1, 1, frames=["cup"]).fit(demos)
    named = BPARHMM(1, 2, 0, frames=["block"]).fit_predict(demos)
    assert named.settings["frames"] == ["robot", "block", "start>block"]


def test_library_skills_keep_their_frame_and_are_recognised_in_a_new_arrangement() -> None:
    """A library learned from reaches in some arrangements recognises the reach and the return
    of a new demonstration in an arrangement it has not seen (frames on); its skills' frames
    and step counts come from the library's own demonstrations."""
    from demoskill.library import SkillLibrary
    from demoskill.segment.known import framed_known_skills
    from demoskill.segment.result import Segmentation

    rng = np.random.default_rng(4)
    demos = _arranged_reaches(rng, 5)
    library_demos, new = demos[:4], demos[4]
    library = SkillLibrary(CHANNELS, 1, DifferenceNormalizer().fit(library_demos))
    truth = np.r_[np.zeros(20, int), np.ones(20, int)]
    names = [d.name for d in library_demos]
    library.add_task("reach", library_demos, Segmentation.from_labels([truth] * 4, names=names))
    prior = MNIWPrior.from_data(
        [library.normalize(d) for d in library_demos], s0_factor=2.5, intercept=True
    )
    known = framed_known_skills(library.known_skills(), ["block"], 1, prior)
    assert known.frame_names == ("robot", "block", "start>block")
    assert known.n.tolist() == library.known_skills().n.tolist()
    # the reach ends over the block, the return at the start: frames that see each end fixed
    assert [known.frame_names[f] for f in known.frames] == ["block", "start>block"]
    model = BPARHMM.framed(n_chains=2, n_iter=60, random_state=0, s0_factor=2.5)
    seg = model.set_params(known_skills=library.known_skills()).fit_predict([new])
    labels = seg.demos[0].labels
    known_labels = {int(k): v for k, v in seg.settings["known_skills"].items()}
    for step, library_id in ((0, 0), (1, 1)):
        values, counts = np.unique(labels[truth == step][2:], return_counts=True)
        assert known_labels.get(int(values[np.argmax(counts)])) == library_id
    assert seg.settings["known"]["frames"] == ["block", "start>block"]
