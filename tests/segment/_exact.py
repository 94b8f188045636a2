"""Exact posterior over (F, z) of a tiny BP-AR-HMM, by enumeration (test helper).

Written independently of the sampler: nothing from ``demoskill.segment`` is imported. The model
is the one of ``../shared/reference/bparhmm.md`` with D = 1, AR order 1 and fixed
hyperparameters (gamma, alpha, kappa, c); theta and eta are integrated out:

- theta_k = (a_k, s2_k): s2_k ~ InvGamma(nu0 / 2, S0 / 2) (the scalar inverse-Wishart
  IW(nu0, S0)), a_k | s2_k ~ N(M, s2_k / K) (the scalar matrix normal with column precision K).
  ``log_marginal_likelihood`` is the normal-inverse-gamma evidence of the steps assigned to
  one skill, derived here from the conjugate update (and checked against numerical integration
  in the tests).
- eta: row j of demo i's transitions is pi_j ~ Dir(alpha + kappa e_j) over the demo's active
  skills, so the modes have the Dirichlet-multinomial probability of their transition counts;
  z_1 is uniform over the demo's active skills.
- Minimum duration d (``TinyModel.min_duration``, 1 = the plain model): the transition out of
  step t is *free* when the run containing t has lasted at least d steps up to and including
  t; at a free step z_{t+1} ~ pi_{z_t}, at any other z_{t+1} = z_t. So every run of z_i but its
  last lasts d steps or more (z of probability 0 otherwise), and p(z_i | F) is 1 / K_i times
  the Dirichlet-multinomial of the transition counts of the *free* steps only
  (``free_transitions``).
- F: the two-parameter Indian buffet process with mass gamma and concentration c, truncated to
  at most ``max_skills`` features (the sampler rejects moves beyond the cap, so it targets the
  truncated posterior). Rows with no feature have probability 0 automatically: their modes
  cannot be drawn.

Labels and the canonical form
-----------------------------
The sampler stores F as an N x K+ matrix whose columns are in an arbitrary order (its history),
with no all-zero column, and z indexes those columns. Column order carries no information, so
states are compared as equivalence classes under permuting the columns of F together with the
values of z.

*Labelled probability.* Give the class [F] of the IBP (Ghahramani, Griffiths & Sollich 2007,
two-parameter form)

    P([F]) = (gamma c)^K+ / prod_h K_h!  exp(-gamma sum_{i=1..N} c / (c + i - 1))
             prod_k B(m_k, N - m_k + c)

(K_h = number of columns with ownership pattern h, m_k = owners of column k) to its
K+! / prod_h K_h! distinct column orders equally, so that one labelled matrix has

    P(F) = (gamma c)^K+ / K+!  exp(...)  prod_k B(m_k, N - m_k + c).

p(z | F) and p(y | z) are equivariant under relabelling, so the labelled joint
P(F) p(z | F) p(y | z) is too.

*Canonical key.* Used skills are renamed 0, 1, ... in order of first use (scanning demo 0's
steps, then demo 1's, ...); the key is (the ownership pattern of each used skill in that order,
the sorted multiset of patterns of the owned-but-unused skills, the renamed z). Two labelled
states have the same key iff a column permutation maps one to the other.

*Class probability.* Summing the labelled joint over all labelled states with one key gives
the class probability. In closed form: a permutation fixes (F, z) iff it only permutes unused
columns of equal pattern (a used column cannot move without changing z), so a class has
K+! / prod_h U_h! labelled members (U_h = unused columns with pattern h) and

    P(class) = (gamma c)^K+ / prod_h U_h!  exp(...)  prod_k B(...)  p(z | F) p(y | z).

``exact_posterior`` enumerates labelled states and sums; ``class_log_weight`` is the closed form;
the tests check that they agree.
"""

from __future__ import annotations

import itertools
import math
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.special import betaln, gammaln, logsumexp

from demoskill.segment.mniw import MNIWPrior
from demoskill.segment.sampler import SamplerSettings

Key = tuple[tuple[tuple[int, ...], ...], tuple[tuple[int, ...], ...], tuple[tuple[int, ...], ...]]


@dataclass(frozen=True)
class TinyModel:
    """Fixed hyperparameters of the enumerated model (scalar MNIW prior, IBP, sticky HMM)."""

    gamma: float = 1.0
    c: float = 1.0
    alpha: float = 1.0
    kappa: float = 2.0
    M: float = 0.0
    K: float = 1.0
    nu0: float = 3.0
    S0: float = 1.0
    max_skills: int = 3
    min_duration: int = 1
    #: Per-demo noise scales with s_1 s_2 = 1 (two demos), integrated out on a grid of
    #: u = log s_1 (:func:`log_data_given_modes_noise`); their iid InvGamma(a, b) prior's b.
    noise_scales: bool = False
    noise_b: float = 2.0


def log_marginal_likelihood(y: np.ndarray, x: np.ndarray, model: TinyModel) -> float:
    """log p(y | x) for y_t = a x_t + e_t, e_t ~ N(0, s2), with (a, s2) normal-inverse-gamma.

    Prior a | s2 ~ N(M, s2 / K), s2 ~ InvGamma(nu0/2, S0/2). Posterior precision
    K_n = K + sum x^2, mean m_n = (K M + sum x y) / K_n, shape a_n = (nu0 + n)/2, rate
    b_n = S0/2 + (sum y^2 + K M^2 - K_n m_n^2)/2; evidence
    (2 pi)^(-n/2) sqrt(K / K_n) Gamma(a_n) / Gamma(a_0) b_0^a_0 / b_n^a_n.
    """
    y = np.asarray(y, float)
    x = np.asarray(x, float)
    if y.size == 0:
        return 0.0
    return float(log_evidence(np.sum(x * x), np.sum(x * y), np.sum(y * y), y.size, model))


def log_evidence(sxx, sxy, syy, n, model: TinyModel):
    """:func:`log_marginal_likelihood` from the sums ``sum x^2, sum x y, sum y^2`` and ``n``
    (scalars or arrays of them)."""
    k_n = model.K + sxx
    m_n = (model.K * model.M + sxy) / k_n
    a_0, b_0 = model.nu0 / 2, model.S0 / 2
    a_n = a_0 + n / 2
    b_n = b_0 + 0.5 * (syy + model.K * model.M**2 - k_n * m_n**2)
    return (
        -0.5 * n * math.log(2 * math.pi)
        + 0.5 * (math.log(model.K) - np.log(k_n))
        + gammaln(a_n)
        - gammaln(a_0)
        + a_0 * math.log(b_0)
        - a_n * np.log(b_n)
    )


def log_ibp_labelled(F: np.ndarray, model: TinyModel) -> float:
    """log P(F) of one labelled matrix (no zero columns): (gamma c)^K+ / K+! exp(...) prod B."""
    n_demos, k_plus = F.shape
    m = F.sum(axis=0)
    harmonic = sum(model.c / (model.c + i) for i in range(n_demos))
    return float(
        k_plus * math.log(model.gamma * model.c)
        - gammaln(k_plus + 1)
        - model.gamma * harmonic
        + np.sum(betaln(m, n_demos - m + model.c))
    )


def free_transitions(zi: Sequence[int], min_duration: int) -> list[tuple[int, int]] | None:
    """The transitions (z_t, z_{t+1}) out of the free steps of one mode sequence, in order, or
    ``None`` when a run other than the last is shorter than ``min_duration`` (probability 0).

    The run length is r_1 = 1 and r_{t+1} = r_t + 1 if z_{t+1} = z_t else 1; the step out of t
    is free when r_t >= min_duration, and a change of skill at a step that is not free is
    impossible. With ``min_duration = 1`` every step is free.
    """
    values = [int(v) for v in np.asarray(zi).tolist()]
    pairs = []
    run = 1
    for a, b in itertools.pairwise(values):
        if run >= min_duration:
            pairs.append((a, b))
        elif b != a:
            return None
        run = run + 1 if b == a else 1
    return pairs


def log_modes_given_features(z: Sequence[np.ndarray], F: np.ndarray, model: TinyModel) -> float:
    """log p(z | F): z_1 uniform over the active skills, Dirichlet-multinomial transitions of
    the free steps; -inf for a z with a skill its demo does not own or a short run."""
    total = 0.0
    for i, zi in enumerate(z):
        active = np.flatnonzero(F[i])
        if not np.all(np.isin(zi, active)):
            return -math.inf
        pairs = free_transitions(zi, getattr(model, "min_duration", 1))
        if pairs is None:
            return -math.inf
        n_active = active.size
        total -= math.log(n_active)
        counts = Counter(pairs)
        for j in active:
            row = np.array([counts.get((int(j), int(k)), 0) for k in active], float)
            prior = model.alpha + model.kappa * (active == j)
            total += gammaln(prior.sum()) - gammaln(prior.sum() + row.sum())
            total += float(np.sum(gammaln(prior + row) - gammaln(prior)))
    return total


def log_data_given_modes(
    ys: Sequence[np.ndarray], xs: Sequence[np.ndarray], z: Sequence[np.ndarray], model: TinyModel
) -> float:
    """log p(y | z) with theta integrated out, skill by skill."""
    y_all = np.concatenate(ys)
    x_all = np.concatenate(xs)
    z_all = np.concatenate(z)
    return sum(
        log_marginal_likelihood(y_all[z_all == k], x_all[z_all == k], model)
        for k in np.unique(z_all)
    )


#: The grid of u = log s_1 on which the noise scales are integrated out.
NOISE_GRID = np.linspace(-6.0, 6.0, 2401)


def log_data_given_modes_noise(
    ys: Sequence[np.ndarray], xs: Sequence[np.ndarray], z: Sequence[np.ndarray], model: TinyModel
) -> float:
    """log p(y | z) with theta and two demos' relative noise scales integrated out.

    Demo i's noise is s_i s2 with s_1 = e^u, s_2 = e^-u. Given u the model is the plain one
    for the demos divided by sqrt(s_i) (each skill's sums are sum_i S_ik / s_i), times
    prod_i s_i^(-n_i / 2); u has the iid inverse-gamma prior restricted to the line,
    exp(-2 b cosh u) (normalised on the grid). Written from these formulas, independently of
    demoskill.segment.noise.
    """
    assert len(ys) == 2, "the relative scales are written out for two demos"
    u = NOISE_GRID
    inv_s = np.stack([np.exp(-u), np.exp(u)])  # 1 / s_i on the grid, (2, G)
    log_prior = -2 * model.noise_b * np.cosh(u)
    log_prior -= logsumexp(log_prior)
    total = log_prior - 0.5 * (ys[0].size * u - ys[1].size * u)  # prod_i s_i^(-n_i/2)
    ks = np.unique(np.concatenate(z))
    for k in ks:
        sums = np.zeros((4, u.size))
        for i in range(2):
            m = np.asarray(z[i]) == k
            y, x = ys[i][m], xs[i][m]
            sums += np.outer([np.sum(x * x), np.sum(x * y), np.sum(y * y), 0.0], inv_s[i])
            sums[3] += m.sum()
        total = total + log_evidence(*sums, model)
    return float(logsumexp(total))


def canonical_key(F: np.ndarray, z: Sequence[np.ndarray]) -> Key:
    """Label-invariant form of (F, z); see the module docstring."""
    F = np.asarray(F, bool)
    order: list[int] = []
    for zi in z:
        for k in np.asarray(zi).tolist():
            if k not in order:
                order.append(k)
    rename = {k: new for new, k in enumerate(order)}
    used = tuple(tuple(int(v) for v in F[:, k]) for k in order)
    unused = tuple(
        sorted(tuple(int(v) for v in F[:, k]) for k in range(F.shape[1]) if k not in rename)
    )
    modes = tuple(tuple(rename[k] for k in np.asarray(zi).tolist()) for zi in z)
    return used, unused, modes


def class_log_weight(key: Key, ys, xs, model: TinyModel) -> float:
    """Closed-form unnormalised log probability of one canonical class (module docstring)."""
    used, unused, modes = key
    columns = list(used) + list(unused)
    F = np.array(columns, dtype=bool).T
    z = [np.array(m, dtype=np.int64) for m in modes]
    log_perm = sum(gammaln(u + 1) for u in Counter(unused).values())
    return (
        log_ibp_labelled(F, model)
        + gammaln(F.shape[1] + 1)
        - log_perm
        + log_modes_given_features(z, F, model)
        + log_data_given_modes(ys, xs, z, model)
    )


def ar1_design(arrays: Sequence[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Targets y_t (t >= 1) and regressors y_{t-1} of each scalar series."""
    ys = [np.asarray(a, float).reshape(-1)[1:] for a in arrays]
    xs = [np.asarray(a, float).reshape(-1)[:-1] for a in arrays]
    return ys, xs


def _labelled_features(n_demos: int, max_skills: int) -> Iterator[np.ndarray]:
    """Every labelled feature matrix F (n_demos x K+, K+ <= max_skills, no empty column,
    every demonstration with at least one feature)."""
    patterns = [p for p in itertools.product((0, 1), repeat=n_demos) if any(p)]
    for k_plus in range(1, max_skills + 1):
        for columns in itertools.product(patterns, repeat=k_plus):
            F = np.array(columns, dtype=bool).T
            if F.any(axis=1).all():
                yield F


def _labelled_modes(
    F: np.ndarray,
    ys: Sequence[np.ndarray],
    allowed: Callable[[Key], bool] | None,
    min_duration: int = 1,
) -> Iterator[tuple[list[np.ndarray], Key]]:
    """Every labelled mode sequence z that F allows (every run but a demo's last at least
    ``min_duration`` steps), with its canonical class (restricted to the classes ``allowed``
    accepts, when given)."""
    per_demo = [
        [
            zi
            for zi in itertools.product(np.flatnonzero(F[i]).tolist(), repeat=ys[i].size)
            if free_transitions(zi, min_duration) is not None
        ]
        for i in range(len(ys))
    ]
    for z_tuple in itertools.product(*per_demo):
        z = [np.array(zi, dtype=np.int64) for zi in z_tuple]
        key = canonical_key(F, z)
        if allowed is None or allowed(key):
            yield z, key


def exact_posterior(
    arrays: Sequence[np.ndarray],
    model: TinyModel,
    allowed: Callable[[Key], bool] | None = None,
) -> dict[Key, float]:
    """Posterior probability of every canonical class of (F, z), by labelled enumeration.

    Parameters
    ----------
    arrays : sequence of 1-D arrays
        The scalar demonstrations (row 0 conditions, rows 1.. are modelled).
    model : TinyModel
    allowed : callable, optional
        Restrict the support (e.g. to the classes a subset of moves can reach from its start),
        renormalising.
    """
    ys, xs = ar1_design(arrays)
    log_weights: dict[Key, list[float]] = {}
    for F in _labelled_features(len(ys), model.max_skills):
        log_f = log_ibp_labelled(F, model)
        for z, key in _labelled_modes(F, ys, allowed, getattr(model, "min_duration", 1)):
            lw = log_f + log_modes_given_features(z, F, model)
            data_term = log_data_given_modes_noise if model.noise_scales else log_data_given_modes
            lw += data_term(ys, xs, z, model)
            log_weights.setdefault(key, []).append(lw)
    keys = list(log_weights)
    lw = np.array([logsumexp(log_weights[k]) for k in keys])
    p = np.exp(lw - logsumexp(lw))
    return dict(zip(keys, p.tolist(), strict=True))


def pooled_chi_square(
    counts: Counter, probs: dict[Key, float], min_expected: float = 5.0
) -> tuple[float, int, int]:
    """Pearson chi-square of observed counts against probabilities, rare cells pooled.

    Cells with expected count below ``min_expected`` are pooled into one cell (and, if that
    pooled cell is still too small, merged with the smallest regular cell). Observed keys
    missing from ``probs`` (impossible states) are returned separately as the third value.

    Returns
    -------
    statistic, degrees of freedom, number of observations outside the support
    """
    n = sum(counts.values())
    outside = sum(v for k, v in counts.items() if k not in probs)
    ordered = sorted(probs, key=lambda k: -probs[k])
    expected = np.array([probs[k] * n for k in ordered])
    observed = np.array([counts.get(k, 0) for k in ordered], float)
    big = expected >= min_expected
    exp_cells = list(expected[big])
    obs_cells = list(observed[big])
    if (~big).any():
        exp_cells.append(expected[~big].sum())
        obs_cells.append(observed[~big].sum())
        if exp_cells[-1] < min_expected and len(exp_cells) > 1:
            exp_cells[-2] += exp_cells.pop()
            obs_cells[-2] += obs_cells.pop()
    e = np.array(exp_cells)
    o = np.array(obs_cells)
    return float(np.sum((o - e) ** 2 / e)), len(e) - 1, outside


# -- hyperparameters integrated out -------------------------------------------------------------
@dataclass(frozen=True)
class HyperPriors:
    """Gamma(shape, rate) priors of gamma, c, alpha, kappa (the sampler's parametrisation)."""

    gamma: tuple[float, float] = (4.0, 2.0)
    c: tuple[float, float] = (4.0, 4.0)
    alpha: tuple[float, float] = (4.0, 2.0)
    kappa: tuple[float, float] = (4.0, 1.0)


def _log_grid(prior: tuple[float, float], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes in u = log x covering the Gamma prior's mass far into both tails;
    returns x, log weights (quadrature weight times the prior density times the Jacobian x)."""
    shape, rate = prior
    lo = stats.gamma.ppf(1e-13, shape, scale=1 / rate)
    hi = stats.gamma.isf(1e-13, shape, scale=1 / rate)
    u_lo, u_hi = math.log(lo) - 1.0, math.log(hi) + 0.5
    nodes, weights = np.polynomial.legendre.leggauss(n)
    u = 0.5 * (u_hi - u_lo) * nodes + 0.5 * (u_hi + u_lo)
    x = np.exp(u)
    log_w = np.log(0.5 * (u_hi - u_lo) * weights) + stats.gamma.logpdf(x, shape, scale=1 / rate) + u
    return x, log_w, u


class HyperIntegrals:
    """The IBP and mode probabilities with the hyperparameters integrated out, and the
    posterior moments of the hyperparameters given (F, z).

    gamma is integrated in closed form (the Gamma prior is conjugate to the IBP's
    gamma^K+ exp(-gamma H_N(c))), c by Gauss-Legendre quadrature in log c, and (alpha, kappa) by
    a two-dimensional Gauss-Legendre rule in (log alpha, log kappa); ``n`` nodes per axis.
    The modes count the transitions of the free steps of ``min_duration`` only.
    """

    def __init__(
        self, priors: HyperPriors, n_demos: int, n: int = 96, min_duration: int = 1
    ) -> None:
        self.priors = priors
        self.n_demos = n_demos
        self.min_duration = min_duration
        self.c, self.log_wc, _ = _log_grid(priors.c, n)
        self.alpha, log_wa, _ = _log_grid(priors.alpha, n)
        self.kappa, log_wk, _ = _log_grid(priors.kappa, n)
        self.log_wak = log_wa[:, None] + log_wk[None, :]
        self.harmonic = np.array(
            [sum(c / (c + i) for i in range(n_demos)) for c in self.c.tolist()]
        )
        self._features: dict = {}
        self._modes: dict = {}
        self._demo_grids: dict = {}

    # F with (gamma, c) integrated out
    def _feature_terms(self, m: tuple[int, ...]) -> tuple[float, dict[str, float]]:
        if m in self._features:
            return self._features[m]
        k_plus = len(m)
        a, b = self.priors.gamma
        c = self.c
        N = self.n_demos
        # log of  int Gamma(gamma; a, b) gamma^K exp(-gamma H) dgamma  (labelled IBP, 1/K+!)
        log_f = (
            self.log_wc
            + k_plus * np.log(c)
            + sum(betaln(mk, N - mk + c) for mk in m)
            + a * math.log(b)
            - gammaln(a)
            + gammaln(a + k_plus)
            - (a + k_plus) * np.log(b + self.harmonic)
            - gammaln(k_plus + 1)
        )
        total = logsumexp(log_f)
        w = np.exp(log_f - total)
        e_gamma_given_c = (a + k_plus) / (b + self.harmonic)
        e_gamma2_given_c = (a + k_plus) * (a + k_plus + 1) / (b + self.harmonic) ** 2
        moments = {
            "gamma": float(w @ e_gamma_given_c),
            "gamma2": float(w @ e_gamma2_given_c),
            "c": float(w @ c),
            "c2": float(w @ c**2),
        }
        self._features[m] = (float(total), moments)
        return self._features[m]

    def log_features(self, F: np.ndarray) -> tuple[float, dict[str, float]]:
        """log of the labelled IBP of F with gamma and c integrated out, and E[gamma | F],
        E[c | F] (and second moments)."""
        return self._feature_terms(tuple(sorted(int(v) for v in F.sum(axis=0))))

    # z with (alpha, kappa) integrated out
    def _demo_log_modes(self, zi: np.ndarray, active: np.ndarray) -> np.ndarray:
        """log p(z_i | F_i, alpha, kappa) on the (alpha, kappa) grid (a valid z_i: see
        :meth:`log_modes`)."""
        n_active = active.size
        counts = Counter(free_transitions(zi, self.min_duration))
        al = self.alpha[:, None]
        ka = self.kappa[None, :]
        out = np.full((al.size, ka.size), -math.log(n_active))
        for j in active.tolist():
            row_total = 0
            for k in active.tolist():
                n = counts.get((j, k), 0)
                if n:
                    beta = al + ka if j == k else al
                    out = out + gammaln(beta + n) - gammaln(beta)
                    row_total += n
            if row_total:
                out = out + gammaln(n_active * al + ka) - gammaln(n_active * al + ka + row_total)
        return out

    def log_modes(self, z: Sequence[np.ndarray], F: np.ndarray) -> tuple[float, dict[str, float]]:
        """log p(z | F) with alpha and kappa integrated out, and E[alpha | z, F], E[kappa | z, F]
        (and second moments); (-inf, {}) for a z with a run too short."""
        if any(free_transitions(zi, self.min_duration) is None for zi in z):
            return -math.inf, {}
        key = []
        for i, zi in enumerate(z):
            active = np.flatnonzero(F[i])
            rename = {int(k): r for r, k in enumerate(active.tolist())}
            key.append((active.size, tuple(rename[int(k)] for k in zi.tolist())))
        key = tuple(key)
        if key not in self._modes:
            log_g = self.log_wak.copy()
            for demo_key in key:
                if demo_key not in self._demo_grids:
                    n_active, zr = demo_key
                    self._demo_grids[demo_key] = self._demo_log_modes(
                        np.array(zr), np.arange(n_active)
                    )
                log_g = log_g + self._demo_grids[demo_key]
            total = logsumexp(log_g)
            w = np.exp(log_g - total)
            wa, wk = w.sum(axis=1), w.sum(axis=0)
            moments = {
                "alpha": float(wa @ self.alpha),
                "alpha2": float(wa @ self.alpha**2),
                "kappa": float(wk @ self.kappa),
                "kappa2": float(wk @ self.kappa**2),
            }
            self._modes[key] = (float(total), moments)
        return self._modes[key]


def exact_posterior_hyper(
    arrays: Sequence[np.ndarray],
    model: TinyModel,
    priors: HyperPriors,
    allowed: Callable[[Key], bool] | None = None,
    n_nodes: int = 96,
) -> tuple[dict[Key, float], dict[str, float]]:
    """As :func:`exact_posterior` with gamma, c, alpha, kappa integrated out under ``priors``
    (``model``'s values of them are ignored).

    The joint the sampler targets is p(gamma) p(c) IBP(F | gamma, c) 1[F admissible] p(alpha)
    p(kappa) p(z | F, alpha, kappa) p(y | z): the IBP is restricted to at most ``max_skills``
    features and rows with a feature *without* renormalising, since the sampler's gamma and c
    updates use the unrestricted IBP (test_geweke.py's forward simulator does the same).

    Returns
    -------
    probs : dict
        Posterior probability of every canonical class.
    moments : dict
        Posterior means of gamma, c, alpha, kappa and of their squares ("gamma2", ...).
    """
    ys, xs = ar1_design(arrays)
    hyper = HyperIntegrals(priors, len(ys), n_nodes, getattr(model, "min_duration", 1))
    log_weights: dict[Key, list[float]] = {}
    moments: dict[Key, list[dict[str, float]]] = {}
    for F in _labelled_features(len(ys), model.max_skills):
        log_f, m_f = hyper.log_features(F)
        for z, key in _labelled_modes(F, ys, allowed, getattr(model, "min_duration", 1)):
            log_z, m_z = hyper.log_modes(z, F)
            log_weights.setdefault(key, []).append(
                log_f + log_z + log_data_given_modes(ys, xs, z, model)
            )
            moments.setdefault(key, []).append({**m_f, **m_z})
    keys = list(log_weights)
    lw_states = np.concatenate([log_weights[k] for k in keys])
    norm = logsumexp(lw_states)
    probs = {k: float(np.exp(logsumexp(log_weights[k]) - norm)) for k in keys}
    names = moments[keys[0]][0].keys()
    means = {}
    for name in names:
        values = np.concatenate([[m[name] for m in moments[k]] for k in keys])
        means[name] = float(np.sum(np.exp(lw_states - norm) * values))
    return probs, means


# -- chi-square tests of a Markov chain's frequencies, and their power ---------------------------
@dataclass(frozen=True)
class ChainChiSquare:
    """A Pearson chi-square of a chain's cell frequencies with the Rao-Scott first-order
    correction for autocorrelation.

    ``statistic`` is Pearson's X^2 divided by ``inflation``, the mean eigenvalue of the design
    effect matrix diag-multinomial^{-1} V (V the long-run covariance of the cell indicators,
    estimated from ``n_batches`` batch means), so that it is approximately chi-square with
    ``dof`` degrees of freedom; ``n / inflation`` is the effective sample size.
    """

    statistic: float
    dof: int
    p_value: float
    n: int
    inflation: float
    cells_of: dict
    probs: np.ndarray

    @property
    def n_effective(self) -> float:
        return self.n / self.inflation

    def power(self, alternative: dict, level: float) -> float:
        """Probability that the test rejects at ``level`` when the chain's probabilities of
        the values are ``alternative`` instead, at this effective sample size: a noncentral
        chi-square with noncentrality n_eff sum_cells (q - p)^2 / p."""
        q = np.zeros_like(self.probs)
        for value, prob in alternative.items():
            q[self.cells_of[value]] += prob
        lam = self.n_effective * float(np.sum((q - self.probs) ** 2 / self.probs))
        critical = stats.chi2.isf(level, self.dof)
        return float(stats.ncx2.sf(critical, self.dof, lam))


def cell_probabilities(
    probs: dict[Key, float],
    statistic: Callable[[Key], object],
    factor: float = 1.0,
    size: Callable[[Key], int] | None = None,
) -> dict:
    """Probabilities of the values of ``statistic(key)``; with ``factor`` != 1, those of the
    tilted posterior q(key) ~ p(key) factor^size(key) (e.g. a posterior wrong by ``factor``
    per skill)."""
    out: dict = {}
    for key, p in probs.items():
        w = p * (factor ** size(key) if size is not None else 1.0)
        value = statistic(key)
        out[value] = out.get(value, 0.0) + w
    total = sum(out.values())
    return {k: v / total for k, v in out.items()}


def pool_cells(probs: dict, min_prob: float) -> dict:
    """Map every value to a cell: the values of probability >= ``min_prob`` are their own
    cells, the others pooled into one (merged with the smallest cell if still too small)."""
    ordered = sorted(probs, key=lambda k: -probs[k])
    big = [k for k in ordered if probs[k] >= min_prob]
    small = [k for k in ordered if probs[k] < min_prob]
    cells = {k: i for i, k in enumerate(big)}
    if small:
        pooled = sum(probs[k] for k in small)
        target = len(big) if pooled >= min_prob or not big else len(big) - 1
        cells.update({k: target for k in small})
    return cells


def chain_chi_square(
    values: Sequence, probs: dict, min_prob: float = 0.005, n_batches: int = 50
) -> ChainChiSquare:
    """Rao-Scott corrected chi-square of the chain ``values`` (in chain order) against the
    exact probabilities ``probs`` of each value; values outside ``probs`` fail it outright."""
    cells_of = pool_cells(probs, min_prob)
    n_cells = max(cells_of.values()) + 1
    p = np.zeros(n_cells)
    for value, prob in probs.items():
        p[cells_of[value]] += prob
    outside = [v for v in values if v not in cells_of]
    if outside:
        raise AssertionError(f"{len(outside)} samples of probability 0, e.g. {outside[0]!r}")
    idx = np.array([cells_of[v] for v in values])
    n = idx.size
    counts = np.bincount(idx, minlength=n_cells)
    pearson = float(np.sum((counts - n * p) ** 2 / (n * p)))
    dof = n_cells - 1
    # long-run covariance of the indicators (all but the last cell) from batch means
    m = n // n_batches * n_batches
    indicators = np.eye(n_cells)[idx[:m], :-1]
    batches = indicators.reshape(n_batches, -1, dof).mean(axis=1)
    long_run = np.atleast_2d(np.cov(batches, rowvar=False, ddof=1)) * (m / n_batches)
    q = p[:-1]
    multinomial_inv = np.diag(1.0 / q) + 1.0 / p[-1]
    inflation = max(float(np.trace(multinomial_inv @ long_run)) / dof, 1.0)
    statistic = pearson / inflation
    return ChainChiSquare(
        statistic, dof, float(stats.chi2.sf(statistic, dof)), n, inflation, cells_of, p
    )


def sampler_settings(model, prior: MNIWPrior, moves, **overrides) -> SamplerSettings:
    """The sampler run against an exact posterior: ``model``'s fixed hyperparameters, skill
    cap and minimum duration, ``prior``, only ``moves``, births from the prior, one shared
    skill to start."""
    options = dict(
        prior=prior,
        order=1,
        gamma=model.gamma,
        alpha=model.alpha,
        kappa=model.kappa,
        c=model.c,
        moves=tuple(moves),
        max_skills=model.max_skills,
        birth_proposal="prior",
        split_merge_trials=2,
        init="one_shared",
    )
    if getattr(model, "min_duration", 1) != 1:
        options["min_duration"] = getattr(model, "min_duration", 1)
    options.update(overrides)
    return SamplerSettings(**options)


def ibp_draw(gamma: float, c: float, n_demos: int, rng: np.random.Generator) -> np.ndarray:
    """Two-parameter IBP by its sequential construction (Ghahramani et al. 2007)."""
    columns: list[list[bool]] = []
    for i in range(n_demos):
        for col in columns:
            m = sum(col)
            col.append(bool(rng.random() < m / (c + i)))
        for _ in range(rng.poisson(gamma * c / (c + i))):
            columns.append([False] * i + [True])
    return np.array(columns, dtype=bool).T.reshape(n_demos, len(columns))
