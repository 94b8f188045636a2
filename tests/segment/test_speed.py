"""Speed equalisation before segmenting: resampling and the labels carried back."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.exceptions import DemoskillError
from demoskill.segment.speed import (
    equalize_speed,
    labels_to_rows,
    mean_step_length,
    resample_rows,
)


def _movement(n: int) -> np.ndarray:
    """One movement (a quarter circle and a rise) sampled at ``n`` rows."""
    s = np.linspace(0.0, 1.0, n)
    return np.column_stack([np.cos(s * np.pi / 2), np.sin(s * np.pi / 2), s**2])


def test_mean_step_length_reference_values():
    x = np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 4.0], [3.0, 5.0]])
    assert mean_step_length(x) == pytest.approx((5.0 + 0.0 + 1.0) / 3)
    assert mean_step_length(x[:1]) == 0.0


def test_resample_rows_keeps_the_rows_it_lands_on_and_lines_straight():
    x = np.array([[0.0, 10.0], [1.0, 20.0], [4.0, 0.0], [5.0, 0.0]])
    out = resample_rows(x, 7)
    np.testing.assert_allclose(out[::2], x)
    line = np.outer(np.arange(6.0), [2.0, -1.0]) + 3.0
    np.testing.assert_allclose(resample_rows(line, 11), np.outer(np.arange(11.0) / 2, [2, -1]) + 3)
    np.testing.assert_array_equal(resample_rows(x, 4), x)


def test_resample_rows_does_not_overshoot_a_step():
    """A gripper closing (0 then 1) stays within [0, 1] (a cubic spline would ring)."""
    step = np.repeat([0.0, 1.0], 6)[:, None]
    out = resample_rows(step, 37)
    assert out.min() >= 0.0 and out.max() <= 1.0
    assert np.all(np.diff(out[:, 0]) >= 0)


def test_resampling_is_smooth_where_linear_interpolation_has_corners():
    s = np.linspace(0, 1, 12)
    x = np.sin(3 * s)[:, None]
    fine = resample_rows(x, 111)
    truth = np.sin(3 * np.linspace(0, 1, 111))
    linear = np.interp(np.linspace(0, 11, 111), np.arange(12), x[:, 0])
    assert np.max(np.abs(fine[:, 0] - truth)) < 0.6 * np.max(np.abs(linear - truth))


def test_the_same_movement_at_three_speeds_becomes_the_same_rows():
    arrays = [_movement(101), _movement(67), _movement(151)]  # speed 1, 1.5, 2/3
    out, warp = equalize_speed(arrays)
    assert warp.n_rows == (101, 67, 151)
    assert warp.n_resampled == (101, 101, 101)  # the median speed is the first one's
    for a in out:
        np.testing.assert_allclose(a, arrays[0], atol=2e-4)
    np.testing.assert_allclose(warp.factors, [1.0, 100 / 66, 100 / 150], rtol=1e-9)
    assert warp.target == pytest.approx(mean_step_length(arrays[0]))
    saved = warp.to_dict()
    assert saved["n_rows"] == [101, 67, 151] and saved["n_resampled"] == [101, 101, 101]
    assert set(saved) == {"target_step", "step_lengths", "factors", "n_rows", "n_resampled"}


def test_labels_return_to_the_given_rows_by_nearest_time():
    arrays = [_movement(101), _movement(51)]
    out, warp = equalize_speed(arrays)
    assert warp.n_resampled[0] == warp.n_resampled[1]  # one speed: the median of the two
    labels = [np.repeat([0, 1], [len(a) // 2, len(a) - len(a) // 2]) for a in out]
    back = labels_to_rows(labels, warp)
    assert [b.size for b in back] == [101, 51]
    for b, n in zip(back, (101, 51), strict=True):
        switch = int(np.argmax(b == 1))
        assert abs(switch / (n - 1) - 0.5) <= 1.0 / (n - 1)  # the switch stays at mid-time
    # rounding to the nearest row, not flooring: rows 0..4 of 5 over 9 resampled rows
    np.testing.assert_array_equal(
        labels_to_rows([np.arange(9)], type(warp)((5,), (9,), (1.0,), 1.0))[0], [0, 2, 4, 6, 8]
    )
    back = labels_to_rows([np.array([0, 0, 1, 1, 2, 2, 2])], type(warp)((4,), (7,), (1.0,), 1.0))
    np.testing.assert_array_equal(back[0], [0, 1, 2, 2])
    with pytest.raises(DemoskillError, match="resampled labels"):
        labels_to_rows([labels[0][:-1], labels[1]], warp)


def test_still_demonstrations_and_minimum_rows():
    still = np.zeros((20, 3))
    out, warp = equalize_speed([still, _movement(30)], min_rows=3)
    assert warp.n_resampled[0] == 20 and out[0].shape == (20, 3)
    # a demonstration far slower than the median would shrink below min_rows: it is clamped
    slow = _movement(2000)
    _, warp = equalize_speed([_movement(10), _movement(11), slow], min_rows=7)
    assert warp.n_resampled[2] == 11  # the median step is the 11-row one's: 11 rows
    _, warp = equalize_speed([_movement(5), _movement(5), _movement(4000)], min_rows=7)
    assert warp.n_resampled[2] == 7  # would be 5: clamped
    with pytest.raises(DemoskillError, match="no demonstrations"):
        equalize_speed([])


def test_compact_labels_renumbers_by_first_appearance_and_drops_vanished_ids():
    """Downsampling can skip a short run; the ids stay 0..K-1."""
    from demoskill.segment.result import compact_labels

    out, mapping = compact_labels([np.array([3, 3, 7]), np.array([7, 5, 5])])
    assert [o.tolist() for o in out] == [[0, 0, 1], [1, 2, 2]]
    assert mapping == {3: 0, 7: 1, 5: 2}
