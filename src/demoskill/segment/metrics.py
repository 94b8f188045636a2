"""Scores of a segmentation against known labels: matched Hamming distance and NMI.

The Hamming distance is the one of the BP-AR-HMM papers (Fox et al. 2014, Hughes et al. 2012):
all demonstrations are concatenated, each estimated label is matched to at most one true label
by the Hungarian algorithm on the contingency table (maximum total agreement), and the distance
is the fraction of time steps whose matched label differs from the true one. Estimated labels
left without a partner (when more skills are found than exist) match nothing, so every step
carrying them counts as an error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment
from sklearn.metrics import normalized_mutual_info_score

from demoskill.exceptions import SegmentationError

LabelsLike = Sequence[Sequence[int] | np.ndarray] | np.ndarray

#: Value given to estimated labels that match no true label in :func:`matched_labels`.
UNMATCHED = -1


def _concatenated(true_labels: LabelsLike, est_labels: LabelsLike) -> tuple[np.ndarray, ...]:
    """Concatenate per-demo label sequences, checking they have the same lengths."""
    true_list = _as_sequences(true_labels, "true_labels")
    est_list = _as_sequences(est_labels, "est_labels")
    if len(true_list) != len(est_list):
        raise SegmentationError(
            f"true_labels has {len(true_list)} sequences but est_labels has {len(est_list)}"
        )
    for i, (t, e) in enumerate(zip(true_list, est_list, strict=True)):
        if t.size != e.size:
            raise SegmentationError(
                f"sequence {i}: {t.size} true labels but {e.size} estimated labels"
            )
    if not true_list or sum(t.size for t in true_list) == 0:
        raise SegmentationError("no labels to compare")
    return np.concatenate(true_list), np.concatenate(est_list)


def _as_sequences(labels: LabelsLike, what: str) -> list[np.ndarray]:
    if isinstance(labels, np.ndarray) and labels.ndim == 1:
        labels = [labels]
    out = []
    for i, seq in enumerate(labels):
        array = np.asarray(seq)
        if array.ndim != 1 or not np.issubdtype(array.dtype, np.integer):
            if array.ndim == 1 and array.size == 0:
                array = array.astype(np.int64)
            else:
                raise SegmentationError(
                    f"{what}[{i}] must be a 1-D sequence of integers; got dtype {array.dtype}, "
                    f"shape {array.shape}"
                )
        out.append(array.astype(np.int64))
    return out


def _matching(true: np.ndarray, est: np.ndarray) -> dict[int, int]:
    """Estimated label -> true label, one-to-one, maximising the number of agreeing steps."""
    true_ids, true_idx = np.unique(true, return_inverse=True)
    est_ids, est_idx = np.unique(est, return_inverse=True)
    table = np.zeros((est_ids.size, true_ids.size), dtype=np.int64)
    np.add.at(table, (est_idx, true_idx), 1)
    rows, cols = linear_sum_assignment(table, maximize=True)
    return {int(est_ids[r]): int(true_ids[c]) for r, c in zip(rows, cols, strict=True)}


def matched_labels(true_labels: LabelsLike, est_labels: LabelsLike) -> list[np.ndarray]:
    """Estimated labels renamed to the true labels they are matched with.

    Parameters
    ----------
    true_labels, est_labels : sequence of 1-D int arrays
        One label sequence per demonstration, the same lengths in both.

    Returns
    -------
    list of 1-D int arrays
        ``est_labels`` with each label replaced by its Hungarian partner among the true labels;
        estimated labels with no partner become :data:`UNMATCHED` (-1).
    """
    true, est = _concatenated(true_labels, est_labels)
    mapping = _matching(true, est)
    renamed = np.array([mapping.get(int(k), UNMATCHED) for k in est], dtype=np.int64)
    lengths = [len(s) for s in _as_sequences(est_labels, "est_labels")]
    return np.split(renamed, np.cumsum(lengths)[:-1])


def hamming_distance(true_labels: LabelsLike, est_labels: LabelsLike) -> float:
    r"""Fraction of time steps whose matched estimated label differs from the true one.

    .. math:: d = \frac{1}{T} \sum_t [\,m(\hat z_t) \ne z_t\,]

    with :math:`m` the one-to-one matching of estimated to true labels that maximises
    agreement over all demonstrations together (Hungarian algorithm); unmatched estimated
    labels count as errors.

    Parameters
    ----------
    true_labels, est_labels : sequence of 1-D int arrays
        One label sequence per demonstration, the same lengths in both.

    Returns
    -------
    float in [0, 1]
    """
    true, _ = _concatenated(true_labels, est_labels)
    renamed = np.concatenate(matched_labels(true_labels, est_labels))
    return float(np.mean(renamed != true))


def normalized_mutual_info(true_labels: LabelsLike, est_labels: LabelsLike) -> float:
    """Normalised mutual information of the concatenated labellings (scikit-learn, arithmetic
    normalisation), in [0, 1]; invariant to renaming labels."""
    true, est = _concatenated(true_labels, est_labels)
    return float(normalized_mutual_info_score(true, est))
