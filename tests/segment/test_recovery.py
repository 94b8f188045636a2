"""Synthetic recovery: data drawn from the model with known skills are segmented correctly."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.segment.estimator import BPARHMM
from demoskill.segment.metrics import hamming_distance, normalized_mutual_info
from demoskill.segment.synthetic import companion_spectral_radius, sample_bparhmm

#: 4 skills shared unevenly by 5 demos: skill 1 by all, skill 3 by two.
OWNERSHIP = np.array(
    [[1, 1, 1, 0], [1, 1, 0, 1], [0, 1, 1, 0], [1, 1, 1, 1], [1, 1, 0, 0]], dtype=bool
)
LENGTHS = [220, 180, 200, 240, 160]


def test_synthetic_data_is_as_specified():
    arrays, labels, params = sample_bparhmm(5, LENGTHS, 2, 4, ownership=OWNERSHIP, seed=3)
    assert [a.shape for a in arrays] == [(n, 2) for n in LENGTHS]
    assert all(companion_spectral_radius(A) < 1 for A in params.A)
    for i, lab in enumerate(labels):
        assert lab.shape == (LENGTHS[i],)
        np.testing.assert_array_equal(np.unique(lab), np.flatnonzero(OWNERSHIP[i]))
        assert np.mean(np.diff(lab) == 0) > 0.9  # sticky
    # same seed, same data
    again, _, _ = sample_bparhmm(5, LENGTHS, 2, 4, ownership=OWNERSHIP, seed=3)
    np.testing.assert_array_equal(np.concatenate(arrays), np.concatenate(again))


def test_bparhmm_recovers_synthetic_skills():
    arrays, labels, _ = sample_bparhmm(5, LENGTHS, 2, 4, ownership=OWNERSHIP, seed=3)
    segmentation = BPARHMM(n_chains=3, n_iter=150, random_state=5).fit_predict(arrays)
    est = segmentation.labels
    distance = hamming_distance(labels, est)
    print(f"Hamming {distance:.3f}, NMI {normalized_mutual_info(labels, est):.3f}, "
          f"{segmentation.n_skills} skills")  # fmt: skip
    assert distance <= 0.05
    assert segmentation.n_skills <= 6


@pytest.mark.slow
@pytest.mark.parametrize("seed", [11, 12, 13, 14, 15])
def test_bparhmm_recovers_other_draws(seed):
    """Other draws at the paper's protocol (10 x 1000; measured 0.019, 0.024, 0.040, 0.025,
    0.030, 4 skills each; at 4 x 300 draw 13 gave 0.055)."""
    arrays, labels, _ = sample_bparhmm(5, LENGTHS, 2, 4, ownership=OWNERSHIP, seed=seed)
    segmentation = BPARHMM(n_chains=10, n_iter=1000, random_state=seed).fit_predict(arrays)
    assert hamming_distance(labels, segmentation.labels) <= 0.05
    assert segmentation.n_skills <= 5
