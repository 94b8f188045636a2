"""VAR sufficient statistics against a direct, step-by-step computation."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.exceptions import LibraryError
from demoskill.library import SkillStats, lagged_regressors, var_sufficient_stats


def direct_stats(values: np.ndarray, labels: np.ndarray, order: int) -> dict[int, list]:
    """Loop over t: x_t = [y_{t-1}; ...; y_{t-r}], y_t; sum the outer products per label."""
    out: dict[int, list] = {}
    for t in range(order, len(values)):
        x = np.concatenate([values[t - lag] for lag in range(1, order + 1)])
        y = values[t]
        entry = out.setdefault(int(labels[t]), [0.0, 0.0, 0.0, 0])
        entry[0] = entry[0] + np.outer(x, x)
        entry[1] = entry[1] + np.outer(y, x)
        entry[2] = entry[2] + np.outer(y, y)
        entry[3] += 1
    return out


@pytest.mark.parametrize("order", [1, 2, 3])
def test_stats_match_direct_computation(rng: np.random.Generator, order: int) -> None:
    values = rng.standard_normal((40, 3))
    labels = np.repeat([4, 1, 4, 7], 10)
    found = var_sufficient_stats(values, labels, order)
    expected = direct_stats(values, labels, order)
    assert sorted(found) == sorted(expected) == [1, 4, 7]
    for skill, (Sxx, Syx, Syy, n) in expected.items():
        stats = found[skill]
        assert stats.Sxx.shape == (3 * order, 3 * order)
        assert stats.Syx.shape == (3, 3 * order)
        np.testing.assert_allclose(stats.Sxx, Sxx, rtol=1e-12)
        np.testing.assert_allclose(stats.Syx, Syx, rtol=1e-12)
        np.testing.assert_allclose(stats.Syy, Syy, rtol=1e-12)
        assert stats.n == n
    # the first `order` steps condition only: n adds up to T - r
    assert sum(s.n for s in found.values()) == 40 - order


def test_lagged_regressors_layout() -> None:
    values = np.arange(12.0).reshape(6, 2)
    X, Y = lagged_regressors(values, 2)
    assert X.shape == (4, 4) and Y.shape == (4, 2)
    # row for t = 2: [y_1; y_0]
    np.testing.assert_array_equal(X[0], [2.0, 3.0, 0.0, 1.0])
    np.testing.assert_array_equal(Y[0], [4.0, 5.0])
    X, Y = lagged_regressors(values[:2], 3)
    assert X.shape == (0, 6) and Y.shape == (0, 2)


def test_stats_add_like_the_data(rng: np.random.Generator) -> None:
    a, b = rng.standard_normal((20, 2)), rng.standard_normal((15, 2))
    sa = var_sufficient_stats(a, np.zeros(20, int), 1)[0]
    sb = var_sufficient_stats(b, np.zeros(15, int), 1)[0]
    total = sa + sb
    assert total.n == 19 + 14
    X = np.concatenate([a[:-1], b[:-1]])
    Y = np.concatenate([a[1:], b[1:]])
    np.testing.assert_allclose(total.Sxx, X.T @ X, rtol=1e-12)
    np.testing.assert_allclose(total.Syx, Y.T @ X, rtol=1e-12)


def test_stats_validation_and_conversion() -> None:
    zeros = SkillStats.zeros(2, 2)
    assert zeros.Sxx.shape == (4, 4) and zeros.Syx.shape == (2, 4) and zeros.n == 0
    same = SkillStats.from_any({"Sxx": zeros.Sxx, "Syx": zeros.Syx, "Syy": zeros.Syy, "n": 0})
    assert same.equals(zeros)
    with pytest.raises(LibraryError, match="inconsistent shapes"):
        SkillStats(np.zeros((3, 3)), np.zeros((2, 4)), np.zeros((2, 2)), 1)
    with pytest.raises(LibraryError, match="must have fields Sxx, Syx, Syy and n"):
        SkillStats.from_any(object())
    with pytest.raises(LibraryError, match="count"):
        SkillStats(zeros.Sxx, zeros.Syx, zeros.Syy, -1)
    with pytest.raises(LibraryError, match="shapes"):
        zeros + SkillStats.zeros(3, 1)
    with pytest.raises(LibraryError, match="order"):
        lagged_regressors(np.zeros((3, 2)), 0)


def test_conversion_to_and_from_the_sampler_stats(rng: np.random.Generator) -> None:
    mniw = pytest.importorskip("demoskill.segment.mniw")
    values = rng.standard_normal((30, 2))
    ours = var_sufficient_stats(values, np.zeros(30, int), 2)[0]
    X, Y = lagged_regressors(values, 2)
    theirs = mniw.SufficientStats.from_data(Y, X)
    converted = ours.to_sufficient_stats()
    assert isinstance(converted, mniw.SufficientStats)
    np.testing.assert_allclose(converted.Sxx, theirs.Sxx, rtol=1e-12)
    np.testing.assert_allclose(converted.Syx, theirs.Syx, rtol=1e-12)
    assert converted.n == theirs.n == 28
    assert SkillStats.from_any(theirs).equals(ours)


def test_regressor_layout_is_the_samplers(rng: np.random.Generator) -> None:
    """Library statistics are used as known features by the sampler: same lags, same order."""
    ardata = pytest.importorskip("demoskill.segment.ardata")
    values = rng.standard_normal((25, 3))
    X, Y = lagged_regressors(values, 3)
    data = ardata.make_ar_data([values], 3)
    np.testing.assert_array_equal(data.X, X)
    np.testing.assert_array_equal(data.Y, Y)
