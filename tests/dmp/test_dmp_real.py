"""The defaults' promises on real and random movements (docs/dmp.md, "Defaults").

- reproduction within 1 % of the segment's extent (RMS over its samples, time-aligned as the
  plan is: from rest at the demonstrated start, at the demonstration's own sample times);
- every plan, to the demonstrated goal or to one moved by up to 10 cm per axis, ends within
  max(1 mm, 0.1 % of the extent) of it (in fact exactly) with zero velocity, soon after τ;
- a segment of :data:`MIN_SEGMENT_ROWS` rows resolves a single movement between its samples.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from demoskill.dmp import DMP, MIN_SEGMENT_ROWS, DMPWarning, PoseDMP

from .demos import angle_between, minimum_jerk, mocap6_segments, random_pose_segment


def rms_norm(error: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(error**2, axis=1))))


def extent(x: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(x, axis=0)))


def test_every_true_mocap6_segment_is_reproduced_and_reached(mocap6_dir, rng):
    segments = mocap6_segments(mocap6_dir)
    assert len(segments) == 38
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 18 rows or more: no short-segment warning
        for name, times, values in segments:
            dmp = DMP().fit(times, values, name=name)
            size = extent(values)
            plan = dmp.plan()
            np.testing.assert_allclose(plan.times[: len(times)], times, atol=1e-9)
            error = rms_norm(plan.positions[: len(times)] - values) / size
            worst = max(worst, error)
            assert error < 0.01, name
            goals = values[-1] + rng.uniform(-0.1, 0.1, size=(2, values.shape[1])) * size
            for trajectory, goal in zip(
                [plan, *dmp.plan_batch(goals=goals)], [values[-1], *goals], strict=True
            ):
                assert np.linalg.norm(trajectory.positions[-1] - goal) <= 1e-3 * size, name
                np.testing.assert_allclose(trajectory.velocities[-1], 0.0, atol=1e-9)
                assert trajectory.duration <= 1.2 * dmp.tau_, name
    assert worst <= 1.05 * DMP().fit_tolerance  # the fit's own tolerance, not luck


@settings(max_examples=12, deadline=None)
@given(
    rows=st.integers(MIN_SEGMENT_ROWS, 70),
    cut=st.booleans(),
    seed=st.integers(0, 2**31 - 1),
)
def test_property_random_poses_are_reproduced_and_reached_at_moved_goals(rows, cut, seed):
    rng = np.random.default_rng(seed)
    times, values, _ = random_pose_segment(rng, rows, cut)
    dmp = PoseDMP().fit(times, values)
    plan = dmp.plan()
    n = len(times)
    position, quaternion, gripper = values[:, :3], values[:, 3:7], values[:, 7:]
    assert rms_norm(plan.positions[:n, :3] - position) < 0.01 * extent(position)
    turned = angle_between(quaternion, quaternion[:1]).max()
    angles = angle_between(plan.positions[:n, 3:7], quaternion)
    assert np.sqrt(np.mean(angles**2)) < 0.01 * max(turned, 0.05)
    if np.ptp(gripper) > 0:
        assert rms_norm(plan.positions[:n, 7:] - gripper) < 0.01 * np.ptp(gripper)
    goals = np.repeat(values[-1:], 4, axis=0)
    goals[:, :3] += rng.uniform(-0.1, 0.1, size=(4, 3))
    turns = Rotation.from_rotvec(rng.uniform(-0.17, 0.17, size=(4, 3)))
    goals[:, 3:7] = (turns * Rotation.from_quat(values[-1, 3:7])).as_quat()
    goals[:, 7] += rng.uniform(-0.01, 0.01, size=4)
    size = extent(position)
    for trajectory, goal in zip(
        [plan, *dmp.plan_batch(goals=goals)], [values[-1], *goals], strict=True
    ):
        end = trajectory.positions[-1]
        assert np.linalg.norm(end[:3] - goal[:3]) <= max(1e-3, 1e-3 * size)
        assert angle_between(end[None, 3:7], goal[None, 3:7])[0] <= 1e-3
        assert abs(end[7] - goal[7]) <= 1e-9
        np.testing.assert_allclose(trajectory.velocities[-1], 0.0, atol=1e-9)
        assert trajectory.duration <= 2.0 * dmp.tau_
        np.testing.assert_allclose(np.linalg.norm(trajectory.positions[:, 3:7], axis=1), 1.0)


def single_movements(n: int, seed: int) -> list:
    """Rest-to-rest reaches with at most one bump (``x(u)`` on ``[0, 1]``), in metres."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        amplitude = rng.choice([-1, 1], size=3) * rng.uniform(0.05, 0.5, size=3)
        bump = rng.uniform(-0.15, 0.15, size=3) * (i % 2)

        def path(u, amplitude=amplitude, bump=bump):
            u = np.asarray(u)
            return np.outer(minimum_jerk(u), amplitude) + np.outer(np.sin(np.pi * u) ** 2, bump)

        out.append(path)
    return out


def between_samples_error(path, rows: int) -> float:
    """RMS error of the plan at 100 Hz against the true movement, fraction of its extent."""
    duration = (rows - 1) / 10.0
    times = np.linspace(0.0, duration, rows)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DMPWarning)
        dmp = DMP().fit(times, path(times / duration))
    fine = np.arange(0.0, duration + 1e-9, 0.01)
    plan = dmp.plan(dt=0.01).positions[: len(fine)]
    truth = path(fine / duration)
    return rms_norm(plan - truth) / extent(truth)


def test_min_segment_rows_is_where_a_single_movement_is_resolved():
    """The measurement behind MIN_SEGMENT_ROWS: with that many rows a reach with at most one
    bump is followed within 1 % between its samples too; with one row fewer it is not."""
    paths = single_movements(40, seed=0)
    at = [between_samples_error(p, MIN_SEGMENT_ROWS) for p in paths]
    below = [between_samples_error(p, MIN_SEGMENT_ROWS - 1) for p in paths]
    assert max(at) < 0.01
    assert max(below) > 0.01


def test_a_short_pose_segment_warns_once_with_its_name():
    times, values, _ = random_pose_segment(np.random.default_rng(3), MIN_SEGMENT_ROWS - 2, False)
    with pytest.warns(DMPWarning) as caught:
        dmp = PoseDMP().fit(times, values, name="demo2 segment 7")
    assert len(caught) == 1  # not one per part (position, orientation, gripper)
    assert str(caught[0].message).startswith("demo2 segment 7: 5 rows")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        dmp.plan()
        dmp.plan(goal=dmp.goal_ + np.r_[0.05, 0, 0, 0, 0, 0, 0, 0])
