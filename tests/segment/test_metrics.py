"""Segmentation scores against hand-computed values."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from demoskill.exceptions import SegmentationError
from demoskill.segment.metrics import (
    UNMATCHED,
    hamming_distance,
    matched_labels,
    normalized_mutual_info,
)


def test_identical_up_to_renaming_is_zero():
    true = [np.array([1, 1, 2, 2, 3]), np.array([3, 3, 1])]
    est = [np.array([7, 7, 0, 0, 5]), np.array([5, 5, 7])]
    assert hamming_distance(true, est) == 0.0
    assert normalized_mutual_info(true, est) == pytest.approx(1.0)


def test_hand_computed_value():
    # true: A A A B B | B C C ; est: x x y y y | y y z
    # contingency (est x true): x:{A:2}, y:{A:1,B:3,C:1}, z:{C:1}
    # best matching x->A, y->B, z->C: agreements 2 + 3 + 1 = 6 of 8 -> distance 2/8.
    true = [np.array([0, 0, 0, 1, 1]), np.array([1, 2, 2])]
    est = [np.array([5, 5, 6, 6, 6]), np.array([6, 6, 9])]
    assert hamming_distance(true, est) == pytest.approx(2 / 8)
    renamed = matched_labels(true, est)
    np.testing.assert_array_equal(renamed[0], [0, 0, 1, 1, 1])
    np.testing.assert_array_equal(renamed[1], [1, 1, 2])


def test_matching_is_one_to_one_not_greedy():
    # est 0 overlaps true 0 on 3 steps and true 1 on 2; est 1 overlaps true 0 on 3 only.
    # Greedy (each est to its majority) would map both to true 0. One-to-one optimum:
    # est1->true0 (3) + est0->true1 (2) = 5 of 8 agreements.
    true = [np.array([0, 0, 0, 1, 1, 0, 0, 0])]
    est = [np.array([0, 0, 0, 0, 0, 1, 1, 1])]
    assert hamming_distance(true, est) == pytest.approx(3 / 8)


def test_extra_estimated_labels_count_as_errors():
    # Over-segmentation: true has one label, est splits it into two halves.
    true = [np.zeros(10, dtype=int)]
    est = [np.r_[np.zeros(6, dtype=int), np.ones(4, dtype=int)]]
    assert hamming_distance(true, est) == pytest.approx(0.4)
    assert np.count_nonzero(matched_labels(true, est)[0] == UNMATCHED) == 4


def test_fewer_estimated_labels():
    true = [np.array([0, 0, 1, 1, 2, 2])]
    est = [np.array([4, 4, 4, 4, 8, 8])]
    assert hamming_distance(true, est) == pytest.approx(2 / 6)


def test_nmi_hand_computed():
    # true 0 0 1 1, est 0 0 0 1: H(T)=ln2, H(E)=-(3/4 ln 3/4 + 1/4 ln 1/4),
    # I = H(T) - H(T|E); H(T|E) = 3/4 * H(2/3, 1/3); arithmetic normalisation.
    true = [np.array([0, 0, 1, 1])]
    est = [np.array([0, 0, 0, 1])]
    h_t = np.log(2)
    h_e = -(0.75 * np.log(0.75) + 0.25 * np.log(0.25))
    h_t_given_e = 0.75 * -(2 / 3 * np.log(2 / 3) + 1 / 3 * np.log(1 / 3))
    expected = (h_t - h_t_given_e) / ((h_t + h_e) / 2)
    assert normalized_mutual_info(true, est) == pytest.approx(expected)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.lists(st.integers(0, 4), min_size=1, max_size=12), min_size=1, max_size=4),
    st.data(),
)
def test_invariant_to_permuting_labels(true_lists, data):
    true = [np.array(t) for t in true_lists]
    est = [
        np.array(data.draw(st.lists(st.integers(0, 3), min_size=len(t), max_size=len(t))))
        for t in true_lists
    ]
    perm = np.array(data.draw(st.permutations(range(4))))
    est_permuted = [perm[e] for e in est]
    d = hamming_distance(true, est)
    assert 0.0 <= d <= 1.0
    assert hamming_distance(true, est_permuted) == pytest.approx(d)
    assert normalized_mutual_info(true, est_permuted) == pytest.approx(
        normalized_mutual_info(true, est)
    )
    assert d == pytest.approx(_brute_force_hamming(np.concatenate(true), np.concatenate(est)))


def _brute_force_hamming(true: np.ndarray, est: np.ndarray) -> float:
    """Best agreement over every one-to-one map of estimated to true labels (tiny cases)."""
    est_ids = np.unique(est).tolist()
    true_ids = np.unique(true).tolist() + [None] * len(est_ids)  # None = unmatched
    best = 0
    for image in itertools.permutations(true_ids, len(est_ids)):
        mapping = dict(zip(est_ids, image, strict=True))
        best = max(best, sum(mapping[e] == t for e, t in zip(est, true, strict=True)))
    return 1.0 - best / true.size


def test_mismatched_lengths_raise():
    with pytest.raises(SegmentationError, match="sequence 1"):
        hamming_distance([[0, 1], [0, 1, 1]], [[0, 1], [0, 1]])
    with pytest.raises(SegmentationError, match="2 sequences"):
        hamming_distance([[0], [1]], [[0]])
    with pytest.raises(SegmentationError, match="integers"):
        hamming_distance([[0.5, 1.0]], [[0, 1]])
