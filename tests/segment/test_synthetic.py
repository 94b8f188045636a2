"""The synthetic-data generators used by the recovery, benchmark and Geweke tests."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from demoskill.exceptions import SegmentationError
from demoskill.segment.synthetic import (
    companion_spectral_radius,
    sample_bparhmm,
    sample_data_given_state,
)


def test_data_given_state_has_the_ar_residuals_of_its_modes():
    A = np.array([[[0.9, 0.0], [0.0, 0.5]], [[-0.5, 0.2], [0.1, 0.3]]])  # (K, D, D r), r = 1
    Sigma = np.array([np.diag([0.2, 0.5]), [[1.0, 0.3], [0.3, 0.4]]])
    modes = [np.r_[np.zeros(3000, int), np.ones(3000, int)]]
    state = SimpleNamespace(A=A, Sigma=Sigma, modes=modes)
    (y,) = sample_data_given_state(state, [6001], np.random.default_rng(0))
    assert y.shape == (6001, 2)
    np.testing.assert_array_equal(y[0], [0.0, 0.0])  # default conditioning row
    for k, rows in ((0, slice(1, 3001)), (1, slice(3001, 6001))):
        residuals = y[rows] - y[rows.start - 1 : rows.stop - 1] @ A[k].T
        # sample covariance within ~4 standard errors (~0.03 for these variances)
        np.testing.assert_allclose(np.cov(residuals.T), Sigma[k], atol=0.06)
        assert np.abs(residuals.mean(axis=0)).max() < 0.06


def test_data_given_state_checks_lengths():
    state = SimpleNamespace(A=np.zeros((1, 1, 1)), Sigma=np.ones((1, 1, 1)), modes=[np.zeros(4)])
    with pytest.raises(SegmentationError, match=r"modes\[0\] has 4 steps; expected 5"):
        sample_data_given_state(state, [6], 0)


def test_order_two_is_stable_and_labelled():
    arrays, labels, params = sample_bparhmm(3, 80, 3, 3, order=2, seed=2)
    assert params.A.shape == (3, 3, 6)
    assert all(companion_spectral_radius(A) < 1 for A in params.A)
    for a, lab in zip(arrays, labels, strict=True):
        assert a.shape == (80, 3) and lab.shape == (80,)
        assert lab[0] == lab[1] == lab[2]  # first r rows copy the label of row r
        assert np.all(np.isfinite(a)) and np.abs(a).max() < 100


def test_bad_arguments():
    with pytest.raises(SegmentationError, match=r"ownership must have shape \(2, 3\)"):
        sample_bparhmm(2, 50, 2, 3, ownership=np.ones((3, 2), bool))
    with pytest.raises(SegmentationError, match="row 1 owns no skill"):
        sample_bparhmm(2, 50, 2, 2, ownership=[[1, 1], [0, 0]])
    with pytest.raises(SegmentationError, match="lengths"):
        sample_bparhmm(2, [50, 1], 2, 2)
