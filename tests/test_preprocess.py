"""Preprocessing: normalisation, resampling, smoothing, slerp, pauses, forward kinematics."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration
from demoskill.exceptions import DemoskillError, InvalidDemonstrationError, NotFittedError
from demoskill.preprocess import (
    DifferenceNormalizer,
    cartesian_from_joints,
    continuous_quaternions,
    decide_preprocessing,
    preprocess_auto,
    preprocess_paper,
    remove_pauses,
    resample,
    smooth,
    still_steps,
)


def _z_quaternion(angle: np.ndarray) -> np.ndarray:
    angle = np.asarray(angle, dtype=float)
    zeros = np.zeros_like(angle)
    return np.stack([zeros, zeros, np.sin(angle / 2), np.cos(angle / 2)], axis=-1)


# -- DifferenceNormalizer --------------------------------------------------------------------
def _random_walks(rng: np.random.Generator) -> list[np.ndarray]:
    walks = []
    for n in (40, 75, 13):
        steps = rng.normal(size=(n, 3)) * np.array([0.01, 3.0, 200.0])
        walks.append(steps.cumsum(axis=0) + np.array([5.0, -2.0, 1e3]))
    return walks


def test_normalizer_pooled_differences_have_unit_variance_and_zero_mean(rng):
    walks = _random_walks(rng)
    scaled = DifferenceNormalizer().fit_transform(walks)
    diffs = np.concatenate([np.diff(x, axis=0) for x in scaled])
    np.testing.assert_allclose(diffs.var(axis=0), 1.0, rtol=1e-12)
    np.testing.assert_allclose(np.concatenate(scaled).mean(axis=0), 0.0, atol=1e-10)


def test_normalizer_pools_without_crossing_sequence_boundaries():
    # two constant-slope sequences far apart: the jump between them must not count
    a = np.arange(10.0)[:, None]
    b = 1e6 + 2.0 * np.arange(10.0)[:, None]
    norm = DifferenceNormalizer().fit([a, b])
    pooled = np.concatenate([np.ones(9), 2.0 * np.ones(9)])
    assert norm.scale_[0] == pytest.approx(pooled.std())


def test_normalizer_reference_values():
    x = np.array([[0.0], [2.0], [2.0], [6.0]])  # differences 2, 0, 4: std sqrt(8/3)
    norm = DifferenceNormalizer().fit([x])
    s = np.sqrt(8.0 / 3.0)
    assert norm.scale_[0] == pytest.approx(s)
    assert norm.mean_[0] == pytest.approx(2.5 / s)
    np.testing.assert_allclose(norm.transform(x)[:, 0], (x[:, 0] / s) - 2.5 / s)


@settings(max_examples=50, deadline=None)
@given(
    arrays(
        float,
        st.tuples(st.integers(2, 30), st.integers(1, 4)),
        elements=st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False),
    )
)
def test_normalizer_is_exactly_invertible(x):
    norm = DifferenceNormalizer().fit([x])
    back = norm.inverse_transform(norm.transform(x))
    np.testing.assert_allclose(back, x, rtol=1e-12, atol=1e-9 * max(1.0, np.abs(x).max()))
    assert np.all(norm.scale_ > 0)


def test_normalizer_constant_channel_gets_scale_one(rng):
    x = np.column_stack([rng.normal(size=50).cumsum(), np.full(50, 7.5)])
    norm = DifferenceNormalizer().fit([x])
    assert norm.scale_[1] == 1.0
    assert norm.mean_[1] == 7.5
    assert np.all(np.isfinite(norm.transform(x)))


def test_normalizer_accepts_demonstrations_and_round_trips_dict(rng):
    walks = _random_walks(rng)
    demos = [Demonstration(np.arange(len(w)) / 10, w, ("a", "b", "c")) for w in walks]
    norm = DifferenceNormalizer().fit(demos)
    out = norm.transform(demos[0])
    assert isinstance(out, Demonstration) and out.channels == ("a", "b", "c")
    again = DifferenceNormalizer.from_dict(norm.to_dict())
    np.testing.assert_array_equal(again.transform(walks[1]), norm.transform(walks[1]))
    np.testing.assert_array_equal(norm.scale_, DifferenceNormalizer().fit(walks).scale_)


def _pose_demo(rng: np.random.Generator, n: int = 60, wobble: float = 1e-3) -> Demonstration:
    """A reach in x y z with a small rotation about z and an open/close gripper."""
    s = np.linspace(0.0, 1.0, n)
    position = np.column_stack([0.3 + 0.3 * s, -0.2 + 0.4 * s**2, 0.4 - 0.2 * s])
    angle = wobble * np.sin(6 * s) + rng.normal(scale=1e-4, size=n)
    gripper = (s > 0.5).astype(float)
    values = np.column_stack([position, _z_quaternion(angle), gripper])
    return Demonstration(s * 6.0, values, CARTESIAN_CHANNELS)


def test_normalizer_lever_rule_scales_quaternions_by_the_movement_they_cause(rng):
    demos = [_pose_demo(rng), _pose_demo(rng, 45)]
    lever = DifferenceNormalizer().fit(demos)
    paper = DifferenceNormalizer(orientation="paper").fit(demos)
    positions = np.concatenate([d.values[:, :3] for d in demos])
    L = np.linalg.norm(positions.max(axis=0) - positions.min(axis=0))
    assert lever.lever_arm_ == pytest.approx(L)
    s_p = np.sqrt(np.mean(paper.scale_[:3] ** 2))
    np.testing.assert_allclose(lever.scale_[3:7], s_p / (2 * L))
    # positions and gripper are scaled as in the paper
    np.testing.assert_array_equal(lever.scale_[[0, 1, 2, 7]], paper.scale_[[0, 1, 2, 7]])
    # a sub-degree wobble weighs far less than a position channel; under the paper's rule
    # it weighs exactly as much
    wobble = np.concatenate([np.diff(lever.transform(d).values[:, 5]) for d in demos])
    assert wobble.std() < 0.05
    wobble = np.concatenate([np.diff(paper.transform(d).values[:, 5]) for d in demos])
    assert wobble.std() == pytest.approx(1.0)
    # a given lever arm is used; plain arrays (no channel names) are scaled per channel
    assert DifferenceNormalizer(lever_arm=0.1).fit(demos).lever_arm_ == 0.1
    arrays = [d.values for d in demos]
    np.testing.assert_array_equal(DifferenceNormalizer().fit(arrays).scale_, paper.scale_)


def test_normalizer_lever_rule_ignores_a_position_axis_that_never_moves(rng):
    demos = [_pose_demo(rng), _pose_demo(rng, 45)]
    flat = [d.replace(values=np.column_stack([d.values[:, :2], np.full(d.n_steps, 0.4),
                                              d.values[:, 3:]])) for d in demos]  # fmt: skip
    lever = DifferenceNormalizer().fit(flat)
    assert lever.scale_[2] == 1.0  # the still axis
    s_p = np.sqrt(np.mean(lever.scale_[:2] ** 2))
    np.testing.assert_allclose(lever.scale_[3:7], s_p / (2 * lever.lever_arm_))


def test_normalizer_round_trips_its_orientation_rule(rng):
    demos = [_pose_demo(rng), _pose_demo(rng, 45)]
    paper = DifferenceNormalizer(orientation="paper").fit(demos)
    assert DifferenceNormalizer.from_dict(paper.to_dict()).orientation == "paper"
    lever = DifferenceNormalizer().fit(demos)
    assert hasattr(lever, "lever_arm_")
    lever.fit([d.values for d in demos])  # no channel names: the rule does not apply
    assert not hasattr(lever, "lever_arm_")
    with pytest.raises(InvalidDemonstrationError, match="'orientation' is 'lever' or 'paper'"):
        DifferenceNormalizer.from_dict({"scale": [1.0, 2.0], "mean": [0.0, 0.0]})


def test_normalizer_lever_rule_keeps_a_large_rotation_large(rng):
    """A quarter turn of the wrist while the hand moves 0.5 m outweighs a position channel."""
    demos = [_pose_demo(rng, wobble=np.pi / 2), _pose_demo(rng, 45, wobble=np.pi / 2)]
    out = DifferenceNormalizer().fit(demos).transform(demos[0]).values
    assert np.diff(out[:, 5]).std() > 1.0


def test_normalizer_errors():
    with pytest.raises(NotFittedError):
        DifferenceNormalizer().transform(np.zeros((3, 2)))
    with pytest.raises(NotFittedError):
        DifferenceNormalizer().to_dict()
    with pytest.raises(InvalidDemonstrationError, match="sequence 1 has 3 dimensions"):
        DifferenceNormalizer().fit([np.zeros((4, 2)), np.zeros((4, 3))])
    with pytest.raises(InvalidDemonstrationError, match="at least two rows"):
        DifferenceNormalizer().fit([np.zeros((1, 2))])
    with pytest.raises(DemoskillError, match="orientation must be"):
        DifferenceNormalizer(orientation="degrees")
    with pytest.raises(DemoskillError, match="lever_arm must be"):
        DifferenceNormalizer(lever_arm=0.0)
    norm = DifferenceNormalizer().fit([np.arange(8.0).reshape(4, 2)])
    with pytest.raises(InvalidDemonstrationError, match="fitted on 2"):
        norm.transform(np.zeros((3, 5)))


# -- resampling and smoothing ----------------------------------------------------------------
def test_sine_resampled_and_smoothed_stays_close_to_analytic(rng):
    # irregular ~50 Hz samples of a 0.3 Hz sine; the paper's 10 Hz + 0.5 s Savitzky-Golay
    freq = 0.3
    times = np.cumsum(rng.uniform(0.015, 0.025, size=1000))
    demo = Demonstration(times, np.sin(2 * np.pi * freq * times)[:, None], ("x",))
    out = smooth(resample(demo, 10.0), window=0.5)
    assert out.rate == pytest.approx(10.0)
    np.testing.assert_allclose(np.diff(out.times), 0.1, atol=1e-9)
    analytic = np.sin(2 * np.pi * freq * out.times)
    error = np.abs(out.values[:, 0] - analytic)
    # stated tolerance, of the unit amplitude: 5e-4 inside (linear interpolation <= 3e-4 plus
    # the filter's bias), 5e-3 in the half-windows at both ends (polynomial fit to one side)
    assert np.max(error[2:-2]) < 5e-4
    assert np.max(error) < 5e-3


def test_smoothing_reduces_noise_on_a_sine(rng):
    times = np.arange(400) / 10.0
    clean = np.sin(2 * np.pi * 0.1 * times)
    noisy = clean + rng.normal(scale=0.05, size=times.shape)
    demo = Demonstration(
        times, np.column_stack([noisy, np.repeat([0.0, 1.0], 200)]), ("x", "gripper")
    )
    for method in ("savgol", "gaussian"):
        out = smooth(demo, window=0.9, method=method)
        err = np.sqrt(np.mean((out.values[:, 0] - clean) ** 2))
        assert err < 0.6 * 0.05, method
        np.testing.assert_array_equal(out.channel("gripper"), demo.channel("gripper"))


def test_resample_keeps_samples_already_on_the_grid():
    times = np.arange(37) / 10.0
    values = np.sin(times)[:, None]
    out = resample(Demonstration(times, values, ("a",)), 10.0)
    np.testing.assert_array_equal(out.times, times)
    np.testing.assert_array_equal(out.values, values)
    assert out.metadata["rate"] == 10.0


def test_resample_interpolates_joints_and_records_rate(rng):
    times = np.cumsum(rng.uniform(0.01, 0.05, size=200))
    joints = np.column_stack([2.0 * times, 1.0 - times])
    demo = Demonstration(times, times[:, None] ** 2, ("a",), joints=joints, joint_names=("p", "q"))
    out = resample(demo, 25.0)
    np.testing.assert_allclose(out.joints, np.column_stack([2.0 * out.times, 1.0 - out.times]))
    assert out.joint_names == ("p", "q") and out.metadata["rate"] == 25.0
    assert out.times[0] == times[0] and out.times[-1] <= times[-1]
    with pytest.raises(InvalidDemonstrationError, match="positive number of Hz"):
        resample(demo, 0.0)


def test_slerp_resampling_keeps_unit_norm_and_takes_the_short_way():
    # 0 rad then 170 deg about z stored with a flipped sign (dot < 0): the short way is the
    # direct turn of 170 deg, midpoint 85 deg; component-wise averaging would not be unit.
    q0 = _z_quaternion(0.0)
    q1 = -_z_quaternion(np.deg2rad(170.0))
    values = np.column_stack([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], np.vstack([q0, q1])])
    demo = Demonstration([0.0, 1.0], values, ("x", "y", "z", "qx", "qy", "qz", "qw"))
    out = resample(demo, 10.0)
    q = out.select(["qx", "qy", "qz", "qw"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    angles = 2 * np.arctan2(q[:, 2], q[:, 3])
    angles = np.mod(angles + np.pi, 2 * np.pi) - np.pi
    np.testing.assert_allclose(angles, np.deg2rad(np.linspace(0, 170, 11)), atol=1e-9)
    assert np.all(np.sum(q[1:] * q[:-1], axis=1) > 0)
    np.testing.assert_allclose(out.channel("x"), np.linspace(0, 1, 11), atol=1e-12)


def test_continuous_quaternions_flips_signs():
    q = _z_quaternion(np.linspace(0, 1, 6))
    q[[2, 4]] *= -1
    demo = Demonstration(np.arange(6.0), q, ("qx", "qy", "qz", "qw"))
    out = continuous_quaternions(demo)
    np.testing.assert_allclose(out.values, _z_quaternion(np.linspace(0, 1, 6)))


def test_preprocess_paper_pipeline():
    times = np.cumsum(np.full(300, 1 / 30))
    angle = 0.5 * np.sin(times)
    q = _z_quaternion(angle)
    q[::7] *= -1  # sign flips of the recording
    values = np.column_stack([np.cos(times), np.sin(times), times, q, times > 5])
    demo = Demonstration(times, values, CARTESIAN_CHANNELS, name="d")
    (out,) = preprocess_paper([demo])
    assert out.rate == pytest.approx(10.0) and out.channels == CARTESIAN_CHANNELS
    qo = out.select(["qx", "qy", "qz", "qw"])
    np.testing.assert_allclose(np.linalg.norm(qo, axis=1), 1.0, atol=1e-12)
    assert np.all(np.sum(qo[1:] * qo[:-1], axis=1) > 0)
    yaw = 2 * np.arctan2(qo[:, 2], qo[:, 3])
    yaw_error = np.mod(yaw - 0.5 * np.sin(out.times) + np.pi, 2 * np.pi) - np.pi
    assert np.max(np.abs(yaw_error)) < 2e-3
    assert set(np.unique(out.channel("gripper")).tolist()) <= {0.0, 0.5, 1.0}


def _pose_recording(rate: float) -> Demonstration:
    """A noisy pose recording of 12 s at ``rate`` Hz (the same motion at every rate)."""
    times = np.arange(0.0, 12.0 + 1e-9, 1.0 / rate)
    noise = np.random.default_rng(5).normal(scale=1e-3, size=(12001, 3))  # on a 1 kHz grid
    rows = np.round(times * 1000).astype(int)
    xyz = np.column_stack([np.cos(times), np.sin(2 * times), 0.1 * times]) + noise[rows]
    values = np.column_stack([xyz, _z_quaternion(0.3 * np.sin(times)), times > 6])
    return Demonstration(times, values, CARTESIAN_CHANNELS, name=f"{rate:g} Hz")


def test_auto_preprocessing_gives_the_same_rows_at_10_30_and_100_hz():
    """The rule of decide_preprocessing: one motion recorded at 10, 30 or 100 Hz reaches the
    sampler as the same rows (the 10 Hz grid is part of the others; every rate is smoothed)."""
    ready = {rate: preprocess_auto([_pose_recording(rate)])[0] for rate in (10, 30, 100)}
    reference = ready[10]
    assert reference.rate == pytest.approx(10.0) and reference.n_steps == 121
    for rate in (30, 100):
        np.testing.assert_allclose(ready[rate].times, reference.times, atol=1e-9)
        np.testing.assert_allclose(ready[rate].values, reference.values, atol=1e-9)
    raw = _pose_recording(10)
    assert np.abs(reference.values[:, :3] - raw.values[:, :3]).max() > 1e-4  # smoothed
    np.testing.assert_array_equal(reference.channel("gripper"), raw.channel("gripper"))


def test_auto_preprocessing_decides_per_recording():
    """A set of two 10 Hz recordings and one 100 Hz recording of one motion (median rate 10
    Hz, which a set-wide rule would keep): the 100 Hz one is resampled, the 10 Hz ones kept,
    and all reach the sampler as the same rows."""
    demos = [_pose_recording(10), _pose_recording(100), _pose_recording(10)]
    decision = decide_preprocessing(demos)
    assert decision["resample"] == [False, True, False]
    assert decision["rates_hz"] == pytest.approx([10.0, 100.0, 10.0])
    assert "1 of 3 recordings above 15 Hz (100-100 Hz) resampled" in decision["reason"]
    slow, fast, _ = preprocess_auto(demos)
    assert fast.n_steps == slow.n_steps == 121
    np.testing.assert_allclose(fast.values, slow.values, atol=1e-9)


def test_auto_preprocessing_smooths_a_slow_recording_at_its_own_rate():
    """At or below 15 Hz the rate is kept and the 0.5 s Savitzky-Golay filter (quadratic)
    applied: a quadratic motion is returned unchanged, a kink is rounded."""
    times = np.arange(0.0, 6.0 + 1e-9, 1 / 12)
    quadratic = np.column_stack([times**2, 1 - times, 3 * times**2 - times])
    kink = np.abs(times - 3.0)
    demos = [
        Demonstration(times, quadratic, ("a", "b", "c"), name="quadratic"),
        Demonstration(times, np.column_stack([kink, kink, kink]), ("a", "b", "c"), name="kink"),
    ]
    decision = decide_preprocessing(demos)
    assert decision["resample"] == [False, False]
    assert decision["rates_hz"] == pytest.approx([12.0, 12.0])
    assert "kept at that rate and smoothed" in decision["reason"]
    same, rounded = preprocess_auto(demos)
    np.testing.assert_array_equal(same.times, times)
    np.testing.assert_allclose(same.values, quadratic, atol=1e-9)
    # 6 samples rounded down to 5; the quadratic 5-point weights (-3, 12, 17, 12, -3) / 35 on
    # |t - 3| at the corner give (-3 (2h) + 12 h + 12 h - 3 (2h)) / 35 = 12 h / 35, h = 1/12 s
    at = np.argmin(np.abs(times - 3.0))
    np.testing.assert_allclose(rounded.values[at], 1 / 35, atol=1e-12)


# -- pauses ----------------------------------------------------------------------------------
def test_remove_pauses_on_a_constructed_signal(rng):
    # move 0->1 in 2 s, stand still 3 s (with sensor noise), move 1->3 in 2 s, at 10 Hz
    x = np.concatenate([np.linspace(0, 1, 21), np.ones(30), np.linspace(1, 3, 21)[1:]])
    x[21:51] += rng.normal(scale=1e-5, size=30)
    times = np.arange(len(x)) / 10.0
    demo = Demonstration(times, np.column_stack([x, 0 * x, 0 * x]), ("x", "y", "z"))
    out = remove_pauses(demo)
    (span,) = out.metadata["pauses_removed"]
    assert span[0] == pytest.approx(2.0, abs=0.11) and span[1] == pytest.approx(5.0, abs=0.11)
    assert out.n_steps == pytest.approx(len(x) - 29, abs=2)
    np.testing.assert_allclose(np.diff(out.times), 0.1, atol=1e-9)
    # both ramps survive untouched, with the pause shrunk to one step between them
    np.testing.assert_array_equal(out.channel("x")[:21], x[:21])
    np.testing.assert_array_equal(out.channel("x")[-21:], x[-21:])
    assert still_steps(demo)[25:45].all() and not still_steps(demo)[:19].any()


def test_remove_pauses_leaves_continuous_motion_alone():
    times = np.arange(200) / 10.0
    demo = Demonstration(times, np.sin(2 * np.pi * 0.2 * times)[:, None], ("a",))
    assert remove_pauses(demo) is demo


# -- forward kinematics ----------------------------------------------------------------------
class PlanarArm:
    """Two links (0.5 m, 0.3 m) turning about z; the hand's yaw is q1 + q2."""

    def forward(self, q):
        a, b = q[0], q[0] + q[1]
        position = np.array(
            [0.5 * np.cos(a) + 0.3 * np.cos(b), 0.5 * np.sin(a) + 0.3 * np.sin(b), 0]
        )
        return position, _z_quaternion(b)


def test_cartesian_from_joints_planar_arm():
    q = np.column_stack([np.linspace(0, 1, 11), np.linspace(0, -0.5, 11)])
    grip = np.linspace(0, 0.04, 11)
    demo = Demonstration(np.arange(11) / 10, np.column_stack([q, grip]), ("j1", "j2", "gripper"))
    out = cartesian_from_joints(demo, PlanarArm())
    assert out.channels == CARTESIAN_CHANNELS
    b = q.sum(axis=1)
    np.testing.assert_allclose(out.channel("x"), 0.5 * np.cos(q[:, 0]) + 0.3 * np.cos(b))
    np.testing.assert_allclose(out.channel("y"), 0.5 * np.sin(q[:, 0]) + 0.3 * np.sin(b))
    np.testing.assert_allclose(out.select(["qx", "qy", "qz", "qw"]), _z_quaternion(b))
    np.testing.assert_array_equal(out.channel("gripper"), grip)
    np.testing.assert_array_equal(out.joints, q)
    assert out.joint_names == ("j1", "j2")


def test_cartesian_from_joints_uses_joint_trajectory_and_checks_output():
    q = np.zeros((3, 2))
    demo = Demonstration(np.arange(3.0), np.zeros((3, 1)), ("gripper",), joints=q)
    out = cartesian_from_joints(demo, PlanarArm())
    np.testing.assert_allclose(out.channel("x"), 0.8)

    class Broken:
        def forward(self, q):
            return np.zeros(3), np.array([0.0, 0.0, 0.0, 2.0])

    with pytest.raises(DemoskillError, match="non-unit quaternion"):
        cartesian_from_joints(demo, Broken())


def test_shared_xy_scales_do_not_change_when_each_sequence_is_turned_about_z():
    """``shared_xy``: x and y share the root mean square of the horizontal steps, so turning
    each sequence about the vertical on its own leaves every scale as it was (the quaternions'
    lever-rule scale included); per-axis scales change."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(7)
    demos = []
    for _ in range(3):
        t = np.arange(50) / 10.0
        xyz = np.c_[0.3 * t + 0.02 * np.sin(3 * t), 0.05 * t**2, 0.1 + 0.02 * t]  # open paths
        q = Rotation.from_rotvec(np.outer(0.2 * t, [0.0, 0.0, 1.0])).as_quat()
        values = np.c_[xyz + rng.normal(0, 1e-3, xyz.shape), q, np.zeros(len(t))]
        demos.append(Demonstration(t, values, CARTESIAN_CHANNELS))

    def turned(demo, yaw):
        turn = Rotation.from_euler("z", yaw)
        values = demo.values.copy()
        values[:, :3] = turn.apply(values[:, :3])
        values[:, 3:7] = (turn * Rotation.from_quat(values[:, 3:7])).as_quat()
        return demo.replace(values=values)

    moved = [turned(d, 0.9 * i) for i, d in enumerate(demos)]
    shared = [
        DifferenceNormalizer("lever", 0.8, shared_xy=True).fit(x).scale_ for x in (demos, moved)
    ]
    np.testing.assert_allclose(shared[1], shared[0], rtol=1e-12)
    assert shared[0][0] == shared[0][1]
    per_axis = [DifferenceNormalizer("lever", 0.8).fit(x).scale_ for x in (demos, moved)]
    assert np.abs(per_axis[1][:2] / per_axis[0][:2] - 1).max() > 0.05
