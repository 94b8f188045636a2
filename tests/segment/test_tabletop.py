"""The tabletop view (`segment/tabletop.py`): exact invariance to the table's symmetries, the
derivatives against closed forms, the lever-arm rule, saving, and what it does for segmenting."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration
from demoskill.exceptions import DemoskillError, InvalidDemonstrationError
from demoskill.segment import BPARHMM
from demoskill.segment.metrics import hamming_distance
from demoskill.segment.tabletop import (
    TabletopNormalizer,
    angular_speeds,
    input_dims,
    normalizer_from_dict,
)
from synthetic_tasks import pick_place_task


def _turned(demo: Demonstration, yaw: float, shift: np.ndarray) -> Demonstration:
    """``demo`` with the scene turned by ``yaw`` about the vertical and moved by ``shift``."""
    turn = Rotation.from_euler("z", yaw)
    values = demo.values.copy()
    values[:, :3] = turn.apply(values[:, :3]) + shift
    values[:, 3:7] = (turn * Rotation.from_quat(values[:, 3:7])).as_quat()
    return demo.replace(values=values)


def _fitted(demos: list[Demonstration]) -> TabletopNormalizer:
    return TabletopNormalizer(lever_arm=0.7).fit(demos)


def test_the_view_is_the_same_when_the_scene_is_turned_and_moved_on_the_table() -> None:
    demos, _ = pick_place_task(0, n_demos=2)
    view = _fitted(demos)
    rng = np.random.default_rng(3)
    for demo in demos:
        moved = _turned(demo, rng.uniform(-np.pi, np.pi), np.r_[rng.normal(0, 0.3, 2), 0.0])
        assert np.abs(moved.values[:, :2] - demo.values[:, :2]).max() > 0.05
        np.testing.assert_allclose(view.transform(moved.values), view.transform(demo.values),
                                   atol=1e-10)  # fmt: skip


def test_the_view_tells_down_from_up_and_a_lift_from_a_reach() -> None:
    demos, _ = pick_place_task(0, n_demos=1)
    view = _fitted(demos)
    flipped = demos[0].values.copy()
    flipped[:, 2] = 0.7 - flipped[:, 2]  # every descent a lift and every lift a descent
    a, b = view.view(demos[0].values), view.view(flipped)
    np.testing.assert_allclose(b[:, 2], -a[:, 2], atol=1e-12)  # vertical velocity changes sign
    np.testing.assert_allclose(b[:, 1], a[:, 1], atol=1e-12)  # horizontal speed does not
    assert np.abs(a[:, 2]).max() > 1e-3


def test_derivatives_against_closed_forms() -> None:
    t = np.arange(40) / 10.0
    radius, rate, climb, spin = 0.2, 0.8, 0.03, 1.3  # m, rad/s, m/s, rad/s
    xyz = np.c_[radius * np.cos(rate * t), radius * np.sin(rate * t), 0.1 + climb * t]
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    q = Rotation.from_rotvec(np.outer(spin * t, axis)).as_quat()
    values = np.c_[xyz, q, np.zeros(len(t))]
    demo = Demonstration(t, values, CARTESIAN_CHANNELS)
    view = TabletopNormalizer(lever_arm=0.5).fit([demo]).view(values)
    dt = 0.1
    chord = 2 * radius * np.sin(rate * dt) / (2 * dt)  # central difference of a circle, per s
    np.testing.assert_allclose(view[1:-1, 0], xyz[1:-1, 2], atol=1e-12)  # height
    np.testing.assert_allclose(view[1:-1, 1], chord * dt, rtol=1e-9)  # horizontal speed per row
    np.testing.assert_allclose(view[:, 2], climb * dt, rtol=1e-9)  # vertical velocity per row
    np.testing.assert_allclose(view[:, 3], 0.5 * spin * dt, rtol=1e-9)  # L |omega| per row
    np.testing.assert_allclose(angular_speeds(q), spin * dt, rtol=1e-9)
    np.testing.assert_allclose(view[:, 4], 0.0)  # the gripper, passed through


def test_the_lever_rule_keeps_a_still_wrist_small() -> None:
    """The angular speed is scaled like the linear speeds, so a wrist that only jitters keeps
    a small weight, however small the jitter (a per-channel scale would blow it up to 1)."""
    demos, _ = pick_place_task(1, n_demos=3)
    rng = np.random.default_rng(0)
    weights = []
    for jitter in (1e-4, 1e-3):
        still = []
        for demo in demos:
            values = demo.values.copy()
            noise = Rotation.from_rotvec(rng.normal(0, jitter, (len(values), 3)))
            values[:, 3:7] = (noise * Rotation.from_euler("x", np.pi)).as_quat()
            still.append(demo.replace(values=values))
        view = _fitted(still)
        scale = view.scale_
        assert scale[3] == pytest.approx(np.sqrt(np.mean(scale[1:3] ** 2)))
        step = np.diff(np.concatenate([view.transform(d.values) for d in still]), axis=0)
        weights.append(step.std(axis=0))
    for w in weights:
        assert w[3] < 0.2 * w[1]
    assert weights[0][3] < 0.3 * weights[1][3]  # ten times the jitter, a larger weight


def test_saved_and_loaded_it_transforms_alike_and_checks_its_input() -> None:
    demos, _ = pick_place_task(2, n_demos=2)
    view = TabletopNormalizer().fit(demos)
    again = normalizer_from_dict(view.to_dict())
    assert isinstance(again, TabletopNormalizer)
    assert again.channels_ == ("height", "horizontal_speed", "vertical_velocity",
                               "angular_speed", "gripper")  # fmt: skip
    np.testing.assert_array_equal(again.transform(demos[1].values), view.transform(demos[1].values))
    assert input_dims(again) == 8 and again.n_dims_ == 5
    with pytest.raises(InvalidDemonstrationError, match="8 recorded channels"):
        again.transform(demos[0].values[:, :7])
    with pytest.raises(InvalidDemonstrationError, match="x y z"):
        TabletopNormalizer().fit([Demonstration(demos[0].times, demos[0].values[:, 3:])])
    saved = view.to_dict()
    broken = saved | {"scale": saved["scale"][:3], "mean": saved["mean"][:3]}
    with pytest.raises(InvalidDemonstrationError, match="5 view channels"):
        normalizer_from_dict(broken)


def _curved(demo: Demonstration, bend: float) -> Demonstration:
    """``demo`` with a sideways bend on its path (PCHIP would not commute with a turn)."""
    values = demo.values.copy()
    u = np.linspace(0.0, 6 * np.pi, len(values))
    values[:, 0] += bend * np.sin(u)
    values[:, 1] += bend * np.sin(1.7 * u) ** 2
    return demo.replace(values=values)


def test_a_segmentation_is_the_same_in_a_turned_and_moved_scene() -> None:
    """Every demonstration turned and moved on its own, one shown faster (so the speeds are
    equalised, by resampling): the sampler's data and the segmentation are unchanged."""
    demos, _ = pick_place_task(3, n_demos=3)
    demos = [_curved(d, 0.03 * (i + 1)) for i, d in enumerate(demos)]
    fast = demos[0]
    t = np.arange(0, fast.times[-1] / 1.6, 0.1)
    values = np.column_stack([np.interp(t * 1.6, fast.times, c) for c in fast.values.T])
    values[:, 3:7] /= np.linalg.norm(values[:, 3:7], axis=1, keepdims=True)
    demos.append(Demonstration(t, values, fast.channels, name="fast"))
    moved = [_turned(d, 1.1 * i, np.array([0.1 * i, -0.2, 0.0])) for i, d in enumerate(demos)]
    fits = [
        BPARHMM(view="tabletop", equalize_speed="auto", n_chains=1, n_iter=30, random_state=5,
                n_jobs=1).fit(x)
        for x in (demos, moved)
    ]  # fmt: skip
    assert fits[0].equalized_speed_ and fits[1].equalized_speed_
    assert fits[0].speed_warp_.n_resampled == fits[1].speed_warp_.n_resampled
    np.testing.assert_allclose(fits[1].data_.Y, fits[0].data_.Y, atol=1e-9)
    for a, b in zip(fits[0].segmentation_.demos, fits[1].segmentation_.demos, strict=True):
        np.testing.assert_array_equal(a.labels, b.labels)


@pytest.mark.parametrize("seed", [0, 1])
def test_demos_in_random_arrangements_share_their_skills_in_the_tabletop_view(seed: int) -> None:
    """Reach and return home in five random scenes: the recorded view gives every scene's
    reaches skills of their own (10-13 skills, Hamming 0.69-0.82 on seeds 0-2 with these
    settings); the tabletop view finds 3-4 (reach and return, split by the gripper's state)
    and is far closer to the truth (0.24-0.25)."""
    demos, truth = pick_place_task(seed)
    true = [d.labels for d in truth.demos]
    hamming = {}
    for view in ("tabletop", "recorded"):
        est = BPARHMM(view=view, n_chains=2, n_iter=150, random_state=seed, n_jobs=1,
                      min_duration=1).fit(demos)  # fmt: skip
        hamming[view] = hamming_distance(true, [d.labels for d in est.segmentation_.demos])
        if view == "tabletop":
            assert len(est.segmentation_.skills) <= 5
            channels = est.normalizer_.channels_
            assert channels[:3] == ("height", "horizontal_speed", "vertical_velocity")
    assert hamming["tabletop"] < 0.35
    assert hamming["recorded"] > hamming["tabletop"] + 0.25


def test_a_faster_demonstration_is_resampled_before_its_speeds_are_taken() -> None:
    """A copy shown 1.5 times faster: after speed equalisation its view is the original's."""
    demos, _ = pick_place_task(4, n_demos=1)
    slow = demos[0]
    t = np.arange(0, slow.times[-1] / 1.5, 0.1)
    fast_values = np.column_stack([np.interp(t * 1.5, slow.times, c) for c in slow.values.T])
    fast = Demonstration(t, fast_values, slow.channels, name="fast")
    est = BPARHMM(view="tabletop", equalize_speed=True, n_chains=1, n_iter=1, n_jobs=1)
    est.fit([slow, fast, slow.replace(name="again")])
    assert est.equalized_speed_
    assert abs(est.speed_warp_.n_resampled[1] - len(slow.times)) <= 2
    slow_rows, fast_rows = est.data_.Ys[0], est.data_.Ys[1]
    m = min(len(slow_rows), len(fast_rows))
    spread = np.ptp(slow_rows, axis=0)
    speeds = [1, 2, 3]  # horizontal speed, vertical velocity, angular speed
    gap = np.abs(fast_rows[:m, speeds] - slow_rows[:m, speeds]).max(axis=0)
    assert np.all(gap < 0.15 * spread[speeds])
    # taken before resampling, the fast copy's per-row speeds would be 1.5 times the slow one's
    raw = [est.normalizer_.view(d.values)[:, 1].max() for d in (slow, fast)]
    assert raw[1] / raw[0] == pytest.approx(1.5, rel=0.05)


def test_bad_view_settings_are_clear_errors() -> None:
    demos, _ = pick_place_task(0, n_demos=2)
    with pytest.raises(DemoskillError, match="view must be one of"):
        BPARHMM(view="table").fit(demos)
    with pytest.raises(DemoskillError, match="x y z channels"):
        BPARHMM(view="tabletop").fit([d.values for d in demos])
    with pytest.raises(DemoskillError, match="frames='none'"):
        BPARHMM(view="tabletop", frames="auto").fit(demos)
    auto = BPARHMM(view="auto", n_chains=1, n_iter=1, n_jobs=1)
    assert auto.fit(demos).view_ == "tabletop"
    assert auto.fit([d.values for d in demos]).view_ == "recorded"


def test_a_library_of_tabletop_skills_is_saved_loaded_and_recognises_them(tmp_path) -> None:
    """A task learned in the tabletop view goes into a library whose statistics are in that
    view; after a save and load, a new demonstration in another arrangement gets its skills
    (at least 90 % of its rows; all of them in this run, 49 % with the recorded view and
    these settings, a scratch run)."""
    import demoskill
    from demoskill.library.model import SkillLibrary

    demos, _ = pick_place_task(5, n_demos=4)
    segmenter = BPARHMM(view="tabletop", n_chains=2, n_iter=100, min_duration=1)
    task = demoskill.learn(demos[:3], seed=1, jobs=1, segmenter=segmenter)
    library = SkillLibrary()
    library.add(task, "pick-place")
    assert isinstance(library.normalizer, TabletopNormalizer) and library.n_dims == 5
    library.save(tmp_path / "lib")
    loaded = SkillLibrary.load(tmp_path / "lib")
    assert isinstance(loaded.normalizer, TabletopNormalizer)
    np.testing.assert_array_equal(loaded.normalize(demos[3]), library.normalize(demos[3]))
    new = demoskill.learn(demos[3:], seed=2, jobs=1, library=loaded, segmenter=segmenter)
    assert isinstance(new.normalizer, TabletopNormalizer)
    rows = np.concatenate([d.labels for d in new.segmentation.demos])
    known = set(new.recognised)
    assert known and np.isin(rows, list(known)).mean() > 0.9


def test_a_still_linear_channel_does_not_set_the_angular_scale() -> None:
    """Planar motion at a constant height: the vertical velocity never changes (its scale is
    the placeholder 1), so the angular speed takes the horizontal speed's scale alone."""
    demos, _ = pick_place_task(1, n_demos=2)
    flat = []
    for demo in demos:
        values = demo.values.copy()
        values[:, 2] = 0.2
        flat.append(demo.replace(values=values))
    scale = TabletopNormalizer().fit(flat).scale_
    assert scale[2] == 1.0
    assert scale[3] == pytest.approx(scale[1])
    # round-off jitter (what smoothing leaves of a flat channel) is still a still channel
    jitter = np.random.default_rng(0)
    rough = []
    for d in flat:
        values = d.values.copy()
        values[:, 2] += jitter.normal(0, 1e-16, len(values))
        rough.append(d.replace(values=values))
    assert TabletopNormalizer().fit(rough).scale_[3] == pytest.approx(scale[1])


def test_resampling_keeps_a_gripper_step_in_its_range() -> None:
    """The spline is used only where a turn mixes the columns (x y and the quaternion); a
    gripper's hard step keeps PCHIP's range (a spline overshoots it by about 10 %)."""
    from demoskill.segment.tabletop import spline_resample_rows

    values = np.zeros((60, 8))
    values[:, 6] = 1.0
    values[:, 0] = np.linspace(0.0, 0.3, 60)
    values[30:, 7] = 1.0  # the gripper closes at once
    out = spline_resample_rows(values, 150, [0, 1, 3, 4, 5, 6])
    assert out[:, 7].min() >= 0.0 and out[:, 7].max() <= 1.0
    np.testing.assert_allclose(out[:, 0], np.linspace(0.0, 0.3, 150), atol=1e-12)


def test_a_given_segmentation_makes_a_library_in_the_segmenters_view() -> None:
    import demoskill

    demos, truth = pick_place_task(6, n_demos=2)
    for segmenter, kind in ((BPARHMM.tabletop(), TabletopNormalizer), (BPARHMM(), None)):
        task = demoskill.learn(demos, segmentation=truth, preprocess="none", segmenter=segmenter)
        if kind is None:
            assert not isinstance(task.normalizer, TabletopNormalizer)
        else:
            assert isinstance(task.normalizer, kind)


def test_a_normaliser_that_reads_other_channels_is_refused() -> None:
    from demoskill.exceptions import LibraryError
    from demoskill.library.model import SkillLibrary

    demos, _ = pick_place_task(2, n_demos=1)
    saved = TabletopNormalizer().fit(demos).to_dict()
    shuffled = ("x", "y", "gripper", "qx", "qy", "qz", "qw", "z")
    with pytest.raises(LibraryError, match="reads the channels"):
        SkillLibrary(shuffled, 1, saved)
    with pytest.raises(LibraryError, match="not usable"):
        SkillLibrary(demos[0].channels, 1, TabletopNormalizer())
    from demoskill.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        TabletopNormalizer().transform(demos[0].values)
    with pytest.raises(DemoskillError, match="view must be one of"):
        BPARHMM(view="bogus").normalizer_for(demos)
    with pytest.raises(InvalidDemonstrationError, match="unknown normaliser kind 'polar'"):
        normalizer_from_dict(saved | {"kind": "polar"})
    permuted = demos[0].replace(values=demos[0].values[:, ::-1], channels=demos[0].channels[::-1])
    with pytest.raises(DemoskillError, match=r"expected the same to match demos\[0\]"):
        BPARHMM.tabletop(n_chains=1, n_iter=1).fit([demos[0], permuted])
