"""Forward passes of a demo's HMM over the skills it owns, and the backward draw of FFBS.

Every pass is the normalised forward recursion with a uniform initial distribution,

.. math::

    \\hat\\alpha_1 \\propto \\tfrac{1}{K_i} p(y_1|k), \\quad
    \\hat\\alpha_t(k) \\propto \\textstyle\\sum_j \\hat\\alpha_{t-1}(j) P_{jk}\\, p(y_t|k),
    \\quad \\log p(y_{1:T}) = \\sum_t \\log c_t,

with :math:`P` the row-normalised block of the demo's transition weights ``eta`` over its
skills (Fox et al. 2009). The kernels:

- :func:`forward_filter`, :func:`forward_log_likelihood`: the recursion in log-sum-exp form from
  the log densities (one exponential per step and skill);
- :func:`scaled_likelihoods` once per sweep, then :func:`forward_scaled`: the densities
  exponentiated once against the row maximum over all skills, so a pass multiplies, keeps the
  running product of the normalisers and takes a logarithm only when it would underflow (a
  step where the demo's skills all underflow is redone from the log densities);
- :func:`shared_flips`: every shared-feature flip of every demo in one call, one scaled pass
  per candidate, cut short (or skipped) once it provably cannot reach the acceptance
  threshold (:func:`scaled_pass`); it leaves each demo's filtered marginals for FFBS.
  (Passes of all of a demo's candidates in one sweep over the steps, recomputed after an
  accept, were measured slower on mocap6: docs/segmentation.md, "Speed".)
- :func:`backward_sample`: the backward draw of forward-filtering backward-sampling
  (:func:`backward_samples`: every demo's in one call).

Random numbers come in drawn by NumPy; the ``*_numpy`` functions are the references the tests
compare against.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)
_inline = numba.njit(cache=True, nogil=True, inline="always")
#: A step whose scaled total falls below this is redone from the log densities.
_UNDERFLOW = 1e-280
#: The running product of normalisers is folded into the log sum below this.
_FOLD = 1e-250
#: The smallest normal double: a running product (>= _FOLD) times a step's normaliser (>
#: _UNDERFLOW) can fall below it, and is then folded as two logarithms instead.
_NORMAL_MIN = 2.2250738585072014e-308
#: A bounded pass stops only when its bound misses the threshold by this much per unit of
#: ``|bound| + |threshold| + T`` (far above the rounding of the sums and of the threshold's
#: terms, so a stop never changes a decision).
_BOUND_SLACK = 1e-8
#: Steps between two checks of a bounded pass (one logarithm each).
_CHECK_EVERY = 32


# -- log-sum-exp recursions ---------------------------------------------------------------------
@_jit
def forward_filter(log_lik: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The recursion from log densities ``(T, K)`` and a row-stochastic ``trans`` (K, K).

    Returns
    -------
    alpha : (T, K) filtered marginals :math:`p(z_t | y_{1:t})`.
    log_norm : (T,) the log normalisers :math:`\\log c_t`.
    """
    T, K = log_lik.shape
    alpha = np.empty((T, K))
    log_norm = np.empty(T)
    lik = np.empty(K)
    for t in range(T):
        m = log_lik[t, 0]
        for k in range(1, K):
            if log_lik[t, k] > m:
                m = log_lik[t, k]
        for k in range(K):
            lik[k] = math.exp(log_lik[t, k] - m)
        total = 0.0
        for k in range(K):
            if t == 0:
                pred = 1.0 / K
            else:
                pred = 0.0
                for j in range(K):
                    pred += alpha[t - 1, j] * trans[j, k]
            alpha[t, k] = pred * lik[k]
            total += alpha[t, k]
        for k in range(K):
            alpha[t, k] /= total
        log_norm[t] = math.log(total) + m
    return alpha, log_norm


def forward_filter_numpy(
    log_lik: np.ndarray, trans: np.ndarray, d: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """NumPy reference of :func:`forward_filter`: the log-sum-exp recursion of the plain HMM
    over :func:`expanded_chain`'s ``K d`` states, then normalised."""
    from scipy.special import logsumexp

    T, K = log_lik.shape
    Q, initial = expanded_chain(trans, d)
    with np.errstate(divide="ignore"):
        log_Q = np.log(Q)
        log_alpha = np.empty((T, K * d))  # unnormalised log p(y_{1:t}, z_t, r_t)
        log_alpha[0] = np.log(initial) + np.repeat(log_lik[0], d)
    for t in range(1, T):
        log_alpha[t] = logsumexp(log_alpha[t - 1][:, None] + log_Q, axis=0)
        log_alpha[t] += np.repeat(log_lik[t], d)
    log_evidence = logsumexp(log_alpha, axis=1)
    possible = np.isfinite(log_evidence)
    alpha = np.zeros_like(log_alpha)  # a step no path reaches: no marginal, and -inf from then on
    alpha[possible] = np.exp(log_alpha[possible] - log_evidence[possible, None])
    before = np.concatenate([[0.0], log_evidence[:-1]])
    log_norm = np.full(T, -np.inf)
    log_norm[possible] = log_evidence[possible] - before[possible]
    return alpha, log_norm


@_jit
def transition_matrix(eta: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Row-normalised ``η[active][:, active]``: the demo's transition matrix π."""
    Ka = active.shape[0]
    P = np.empty((Ka, Ka))
    for a in range(Ka):
        s = 0.0
        for b in range(Ka):
            P[a, b] = eta[active[a], active[b]]
            s += P[a, b]
        for b in range(Ka):
            P[a, b] /= s
    return P


@_jit
def forward_log_likelihood(
    log_lik: np.ndarray, eta: np.ndarray, active: np.ndarray, d: int = 1
) -> float:
    """:math:`\\log p(y^{(i)} | F, \\theta, \\eta)` over the active skills, z marginalised.

    Parameters
    ----------
    log_lik : (T, K) the demo's rows of the likelihood matrix (all skills).
    eta : (K, K) the demo's transition weights. active : (K_i,) skill indices.
    d : the minimum duration of a run (steps); 1: :func:`forward_filter`'s log normalisers
        summed, above 1 the pass of :func:`forward_scaled`.
    """
    if d > 1:
        lik, shift = scaled_likelihoods(log_lik)
        return forward_scaled(lik, shift, log_lik, eta, active, np.empty((0, 0)), d)
    _, log_norm = forward_filter(log_lik[:, active], transition_matrix(eta, active))
    total_log = 0.0
    for t in range(log_norm.shape[0]):  # in order, as the filter's steps
        total_log += log_norm[t]
    return total_log


def forward_log_likelihood_numpy(
    log_lik: np.ndarray, eta: np.ndarray, active: np.ndarray, d: int = 1
) -> float:
    """NumPy reference of :func:`forward_log_likelihood`."""
    sub = eta[np.ix_(active, active)]
    trans = sub / sub.sum(axis=1, keepdims=True)
    _, log_norm = forward_filter_numpy(log_lik[:, active], trans, d)
    return float(log_norm.sum())


# -- states with a run length (the minimum duration) ---------------------------------------------
@_jit
def message_width(K: int, d: int) -> int:
    """Columns of a row of filtered marginals over ``K`` skills with minimum duration ``d``:
    ``K`` (``d = 1``), or the ``K d`` mantissas and ``K d`` levels of :func:`scaled_pass`."""
    return K if d == 1 else 2 * K * d


def expanded_chain(trans: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-duration chain as a plain HMM over ``K d`` states: ``(Q, initial)``, the
    ``(K d, K d)`` transition matrix and the initial distribution (the NumPy references use
    it; the kernels never build it).

    State ``b d + r - 1`` is skill ``b`` at run length ``r`` (clipped at ``d``): a run shorter
    than ``d`` goes on, ``(b, r) -> (b, r + 1)``; one of ``d`` or more steps stays with
    :math:`P_{bb}` or leaves for skill ``a`` with :math:`P_{ba}`, entering it at ``r = 1``.
    Every run starts at ``r = 1``, each skill with probability ``1 / K``.
    """
    K = trans.shape[0]
    Q = np.zeros((K * d, K * d))
    for b in range(K):
        for r in range(d - 1):
            Q[b * d + r, b * d + r + 1] = 1.0
        free = b * d + d - 1
        for a in range(K):
            Q[free, a * d + (d - 1 if a == b else 0)] = trans[b, a]
    initial = np.zeros(K * d)
    initial[::d] = 1.0 / K
    return Q, initial


# -- scaled recursions --------------------------------------------------------------------------
@_jit
def scaled_likelihoods(log_lik: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``lik[t, k] = exp(log_lik[t, k] - shift[t])`` with ``shift[t] = max_k log_lik[t, k]``."""
    T, K = log_lik.shape
    lik = np.empty((T, K))
    shift = np.empty(T)
    for t in range(T):
        m = -np.inf
        for k in range(K):
            if log_lik[t, k] > m:
                m = log_lik[t, k]
        shift[t] = m
        for k in range(K):
            lik[t, k] = math.exp(log_lik[t, k] - m)
    return lik, shift


@_jit
def forward_scaled(
    lik: np.ndarray,
    shift: np.ndarray,
    log_lik: np.ndarray,
    eta: np.ndarray,
    active: np.ndarray,
    messages: np.ndarray,
    d: int = 1,
    mant=None,
    lev=None,
) -> float:
    """:func:`forward_log_likelihood` from :func:`scaled_likelihoods` of the demo's rows.

    One reciprocal and no logarithm per step: the normalisers' running product is folded
    into the log sum only when it nears underflow. If ``messages`` has rows, the filtered
    marginals go to ``messages[:, :message_width(K_i, d)]`` (for FFBS; with ``d > 1`` as
    :func:`runs_pass` stores them). ``mant``, ``lev`` as in :func:`scaled_pass`.
    """
    P = transition_matrix(eta, active)
    return scaled_pass(lik, shift, log_lik, P, active, messages, np.empty(0), -np.inf, d, mant, lev)


@_jit
def scaled_pass(
    lik: np.ndarray,
    shift: np.ndarray,
    log_lik: np.ndarray,
    P: np.ndarray,
    active: np.ndarray,
    messages: np.ndarray,
    bound: np.ndarray,
    threshold: float,
    d: int = 1,
    mant=None,
    lev=None,
) -> float:
    r"""The recursion of :func:`forward_scaled` with the transition matrix ``P`` given,
    optionally cut short when its result cannot reach ``threshold``; with ``d > 1`` the pass
    of :func:`runs_pass`, from ``mant``, ``lev`` (:func:`levelled_likelihoods` of every
    skill's column, computed once for many passes over the same rows) or, without them, from
    the densities of the ``active`` skills levelled here.

    ``bound`` (T,), if it has entries, bounds every step's log normaliser from above,
    :math:`\log c_t \le b_t` (e.g. :math:`b_t = \max_{k \in \text{active}} \log p(y_t | k)`,
    since :math:`c_t = \sum_k \hat\alpha_{t|t-1}(k)\, p(y_t | k)` with predictions summing
    to 1). Then :math:`\log p(y_{1:T}) \le \log p(y_{1:t}) + \sum_{s > t} b_s`: the pass
    returns ``-inf`` before its first step when :math:`\sum_s b_s` is below ``threshold``,
    and at every :data:`_CHECK_EVERY`-th step when the partial sum plus the remaining bound
    is, both with a slack of :data:`_BOUND_SLACK` ``(|sum b| + |threshold| + T)``. Otherwise it
    returns exactly what :func:`forward_scaled` does (the same operations in the same order).
    """
    T = lik.shape[0]
    Ka = active.shape[0]
    store = messages.shape[0] > 0
    checked = bound.shape[0] > 0
    remaining = 0.0
    limit = -np.inf
    if checked:
        for t in range(T):
            remaining += bound[t]
        limit = threshold - _BOUND_SLACK * (abs(remaining) + abs(threshold) + T)
        if remaining < limit:
            return -np.inf
    if d > 1:
        if mant is None:
            mant_a, lev_a = levelled_likelihoods(lik, log_lik, shift, active)
            return runs_pass(
                mant_a, lev_a, shift, P, np.arange(Ka), messages, bound, limit, remaining, d
            )
        return runs_pass(mant, lev, shift, P, active, messages, bound, limit, remaining, d)
    prev = np.empty(Ka)
    pred = np.empty(Ka)
    post = np.empty(Ka)
    log_sum = 0.0
    product = 1.0
    for t in range(T):
        log_sum += shift[t]
        if t == 0:
            for b in range(Ka):
                pred[b] = 1.0 / Ka
        else:
            for b in range(Ka):
                pred[b] = 0.0
            for a in range(Ka):
                pa = prev[a]
                for b in range(Ka):
                    pred[b] += pa * P[a, b]
        total = 0.0
        for b in range(Ka):
            post[b] = pred[b] * lik[t, active[b]]
            total += post[b]
        if total > _UNDERFLOW:
            folded = product * total
            if folded < _FOLD:
                if folded < _NORMAL_MIN:  # both tiny: the product would lose its digits
                    log_sum += math.log(product) + math.log(total)
                else:
                    log_sum += math.log(folded)
                product = 1.0
            else:
                product = folded
        else:  # the demo's skills all underflow against the row maximum: own shift
            m = log_lik[t, active[0]]
            for a in range(1, Ka):
                m = max(m, log_lik[t, active[a]])
            total = 0.0
            for b in range(Ka):
                post[b] = pred[b] * math.exp(log_lik[t, active[b]] - m)
                total += post[b]
            log_sum += m - shift[t] + math.log(total)
        inv = 1.0 / total
        for b in range(Ka):
            prev[b] = post[b] * inv
        if store:
            for b in range(Ka):
                messages[t, b] = prev[b]
        if checked:
            remaining -= bound[t]
            if t % _CHECK_EVERY == _CHECK_EVERY - 1:
                if log_sum + math.log(product) + remaining < limit:
                    return -np.inf
    return log_sum + math.log(product)


#: A minimum-duration pass keeps every state's mass as ``m 2^(LEVEL l)``: a mantissa in
#: [2^-LEVEL, 2^LEVEL) and an integer level (a zero mass has level :data:`_ZERO_LEVEL`, so that
#: it never sets the highest level). Every density enters as such a pair too
#: (:func:`levelled_likelihoods`), so one step moves a mantissa by a level or two at most.
_LEVEL = 100
_NO_LEVEL = -(2**62)
_ZERO_LEVEL = -(2**60)
#: A log density more than this far below its row's best is taken as 0: its level (about
#: 1.4e13 levels down) summed over 40 000 steps still stays far above :data:`_ZERO_LEVEL`.
_LOWEST_LOG = -1e15
_LN2 = math.log(2.0)
_HIGH = 2.0**_LEVEL
_LOW = 2.0**-_LEVEL
#: 2^(-LEVEL j) for j = 0..10: a mass brought down j levels (10 or more: below 2^-1000 of the
#: term it is added to, dropped).
_DOWN = np.array([2.0 ** (-_LEVEL * j) for j in range(10)] + [0.0])


@_inline
def _density_factor(lik_tb: float, log_tb: float, shift_t: float) -> tuple[float, int]:
    """``exp(log_tb - shift_t)`` as a mantissa in [2^-LEVEL, 1] and a level (``(lik_tb, 0)``
    unless it is below 2^-LEVEL; such a density from its logarithm; zero as ``(0, 0)``)."""
    if lik_tb >= _LOW:
        return lik_tb, 0
    x = log_tb - shift_t
    if not x > _LOWEST_LOG:  # -inf, NaN in a row where every density is 0, or as good as 0
        return 0.0, 0
    k = int(math.ceil(x / (_LEVEL * _LN2)))  # noqa: RUF046 (numba: an int either way)
    return min(1.0, max(_LOW, math.exp(x - k * _LEVEL * _LN2))), k


@_inline
def _down(x: float, levels: int) -> float:
    """``x 2^(-LEVEL levels)``, ``levels >= 0`` (0 from 10 levels on; no branch; the index
    kept in the table whatever ``levels`` is)."""
    return x * _DOWN[min(max(levels, 0), 10)]


@_inline
def _renormalised(v: float, level: int) -> tuple[float, int]:
    """``(v, level)`` with ``v`` moved into [2^-LEVEL, 2^LEVEL) by whole levels; a zero gets
    :data:`_ZERO_LEVEL`."""
    if _LOW <= v < _HIGH:
        return v, level
    if v == 0.0:
        return 0.0, _ZERO_LEVEL
    while v < _LOW:
        v *= _HIGH
        level -= 1
    while _HIGH <= v < np.inf:
        v *= _LOW
        level += 1
    return v, level


@_jit
def levelled_likelihoods(
    lik: np.ndarray, log_lik: np.ndarray, shift: np.ndarray, columns: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The densities of skills ``columns`` as mantissas in [2^-100, 1] and levels, ``(T, n)``
    each (:func:`_density_factor`; a zero density as a zero mantissa); computed once for the
    many passes of a demo's flips."""
    T, n = lik.shape[0], columns.shape[0]
    mant = np.empty((T, n))
    lev = np.empty((T, n), dtype=np.int64)
    for t in range(T):
        for b in range(n):
            c = columns[b]
            mant[t, b], lev[t, b] = _density_factor(lik[t, c], log_lik[t, c], shift[t])
    return mant, lev


@_jit
def runs_pass(
    mant: np.ndarray,
    lev: np.ndarray,
    shift: np.ndarray,
    P: np.ndarray,
    columns: np.ndarray,
    messages: np.ndarray,
    bound: np.ndarray,
    limit: float,
    remaining: float,
    d: int,
) -> float:
    """The forward pass over the ``Ka d`` states of :func:`expanded_chain`, ``d > 1``, from
    :func:`levelled_likelihoods`: skill ``b``'s density at step ``t`` is ``mant[t, columns[b]]
    2^(100 lev[t, columns[b]])`` (times ``exp(shift[t])``).

    Masses are mantissas with levels, ``m 2^(100 l)`` (times the shifts' product), so no state
    is lost to underflow however far the skills' densities part: with a minimum duration a state
    far below another can still win later (an older run may leave when a younger one may not).
    (A transition probability below about 1e-278 times a mantissa can still underflow; the plain
    pass, normalised every step, loses such paths too.) A skill's ``d - 1`` young states (runs
    shorter than ``d``) all take the same density every step, so they are kept divided by the
    skill's running product of densities ``C_b`` in a ring (row ``t mod (d - 1)`` is the run
    that entered ``d - 1`` steps ago and leaves for the ``d``-step state now, then takes the run
    entering now, whose mass ``e_b p_t(b)`` over ``C_b`` after the step is ``e_b`` over ``C_b``
    before it): a step costs ``Ka^2 + O(Ka)``, not ``Ka d``. The mass ``e_b`` entering skill
    ``b`` is summed from the other skills' ``d``-step states at the highest level among them
    (a term ten or more levels below it is dropped). A step's arithmetic has
    no branch; the mantissas are then moved back into range, which a step needs for a few of
    them only.

    ``messages`` rows, if stored, have the layout of :func:`message_width`: the mantissa of
    state ``b d + r`` in column ``b d + r`` and its level in column ``Ka d + b d + r``, for
    the states the backward draw reads: every skill's ``d``-step state (``r = d - 1``) and
    its ``d - 1``-step one (``r = d - 2``) at every step, and all states at the last step
    (the other columns are left as they were). ``bound``, ``limit`` as in
    :func:`scaled_pass` (``limit`` with its slack), ``remaining`` the sum of ``bound``.
    """
    T = mant.shape[0]
    Ka = columns.shape[0]
    S = Ka * d
    last = d - 1
    ring = d - 1
    store = messages.shape[0] > 0
    checked = bound.shape[0] > 0
    stay = np.empty(Ka)
    move = P.copy()  # the transitions out of a d-step state into another skill
    for a in range(Ka):
        stay[a] = P[a, a]
        move[a, a] = 0.0
    fm = np.zeros(Ka)  # the d-step states
    fl = np.full(Ka, _ZERO_LEVEL, dtype=np.int64)
    ym = np.zeros((ring, Ka))  # the young states over C_b
    yl = np.full((ring, Ka), _ZERO_LEVEL, dtype=np.int64)
    cm = np.ones(Ka)  # C_b
    cl = np.zeros(Ka, dtype=np.int64)
    enter = np.empty(Ka)
    enter_l = np.empty(Ka, dtype=np.int64)
    free = np.empty(Ka)
    m = np.empty(Ka)
    k = np.empty(Ka, dtype=np.int64)
    log_sum = 0.0
    for t in range(T):
        log_sum += shift[t]
        q = t % ring  # leaves now, then holds the run entering now
        for b in range(Ka):
            m[b], k[b] = mant[t, columns[b]], lev[t, columns[b]]
        if t == 0:
            for b in range(Ka):
                enter[b], enter_l[b] = 1.0 / Ka, 0
        else:
            top, first, second = _ZERO_LEVEL, 0, _ZERO_LEVEL
            for a in range(Ka):
                if fl[a] > top:
                    top, first, second = fl[a], a, top
                elif fl[a] > second:
                    second = fl[a]
            for a in range(Ka):
                free[a] = _down(fm[a], top - fl[a])
            for b in range(Ka):
                enter[b], enter_l[b] = 0.0, top
            for a in range(Ka):
                for b in range(Ka):
                    enter[b] += free[a] * move[a, b]
            if top - second >= 10:
                # the highest state's own skill gains nothing from it: its entering mass is
                # summed at the highest of the other skills' levels, which the sum drops
                x = 0.0
                for a in range(Ka):
                    if a != first:
                        x += _down(fm[a], second - fl[a]) * move[a, first]
                enter[first], enter_l[first] = x, second
        for b in range(Ka):
            if enter[b] < 2.0**-800:  # keep its digits through the division below
                enter[b], enter_l[b] = _renormalised(enter[b], enter_l[b])
        young, young_l = ym[q], yl[q]
        for b in range(Ka):
            # the run of d - 1 steps becomes a d-step one, joining the d-step state's stay
            old_l = young_l[b] + cl[b]
            level = max(old_l, fl[b])
            x = _down(young[b] * cm[b], level - old_l) + _down(fm[b] * stay[b], level - fl[b])
            fm[b], fl[b] = x * m[b], level + k[b]
            young[b], young_l[b] = enter[b] / cm[b], enter_l[b] - cl[b]
            cm[b], cl[b] = cm[b] * m[b], cl[b] + k[b]
        for b in range(Ka):
            fm[b], fl[b] = _renormalised(fm[b], fl[b])
            young[b], young_l[b] = _renormalised(young[b], young_l[b])
            if m[b] == 0.0:  # impossible here: no young state survives
                for j in range(ring):
                    ym[j, b], yl[j, b] = 0.0, _ZERO_LEVEL
                cm[b], cl[b] = 1.0, 0
            else:
                cm[b], cl[b] = _renormalised(cm[b], cl[b])
        if store:
            for b in range(Ka):
                base = b * d
                messages[t, base + last] = fm[b]
                messages[t, S + base + last] = fl[b]
                if t == T - 1:
                    for r in range(ring):  # the young state of r + 1 steps entered at t - r
                        j = (t - r) % ring
                        messages[t, base + r] = ym[j, b] * cm[b]
                        messages[t, S + base + r] = yl[j, b] + cl[b]
                else:
                    j = (t + 1) % ring  # the young state of d - 1 steps
                    messages[t, base + last - 1] = ym[j, b] * cm[b]
                    messages[t, S + base + last - 1] = yl[j, b] + cl[b]
        if checked:
            remaining -= bound[t]
            if t % _CHECK_EVERY == _CHECK_EVERY - 1:
                if log_sum + _run_log_total(fm, fl, ym, yl, cm, cl) + remaining < limit:
                    return -np.inf
    return log_sum + _run_log_total(fm, fl, ym, yl, cm, cl)


@_jit
def _run_log_total(fm, fl, ym, yl, cm, cl) -> float:
    """``log`` of the total mass of :func:`runs_pass`'s states."""
    ring, Ka = ym.shape
    top = _ZERO_LEVEL
    for b in range(Ka):
        top = max(top, fl[b])
        for j in range(ring):
            top = max(top, yl[j, b] + cl[b])
    if top <= _ZERO_LEVEL // 2:
        return -np.inf
    total = 0.0
    for b in range(Ka):
        total += _down(fm[b], top - fl[b])
        for j in range(ring):
            total += _down(ym[j, b] * cm[b], top - yl[j, b] - cl[b])
    return math.log(total) + top * _LEVEL * _LN2


@_jit
def largest_log_density(log_lik: np.ndarray, columns: np.ndarray) -> np.ndarray:
    """``(T,)``: the largest of ``log_lik[t, columns]`` at every step, the per-step bound of
    :func:`scaled_pass` for a pass over the skills ``columns``."""
    out = np.empty(log_lik.shape[0])
    for t in range(log_lik.shape[0]):
        m = log_lik[t, columns[0]]
        for a in range(1, columns.shape[0]):
            m = max(m, log_lik[t, columns[a]])
        out[t] = m
    return out


@_jit
def top_two(log_lik: np.ndarray, owned: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per row of ``log_lik`` (T, K): the largest entry among the ``owned`` (K,) columns, its
    column (the first of ties) and the largest among the others (``-inf`` if none)."""
    T, K = log_lik.shape
    best = np.full(T, -np.inf)
    top = np.full(T, -1, dtype=np.int64)
    second = np.full(T, -np.inf)
    for t in range(T):
        for k in range(K):
            if owned[k]:
                v = log_lik[t, k]
                if top[t] < 0 or v > best[t]:
                    second[t] = best[t]
                    best[t] = v
                    top[t] = k
                elif v > second[t]:
                    second[t] = v
    return best, top, second


@_jit
def flip_bound(
    log_lik: np.ndarray,
    best: np.ndarray,
    top: np.ndarray,
    second: np.ndarray,
    k: int,
    switch_off: bool,
    out: np.ndarray,
) -> None:
    """Into ``out`` (T,): the per-step bound of :func:`scaled_pass` for the owned skills of
    :func:`top_two` with skill ``k`` switched off (or on): the largest log density among
    them."""
    for t in range(out.shape[0]):
        if switch_off:
            out[t] = second[t] if top[t] == k else best[t]
        else:
            out[t] = max(best[t], log_lik[t, k])


# -- the shared-feature flips -------------------------------------------------------------------
@_jit
def shared_flips(
    lik: np.ndarray,
    shift: np.ndarray,
    log_lik: np.ndarray,
    offsets: np.ndarray,
    eta: np.ndarray,
    features: np.ndarray,
    order: np.ndarray,
    log_u: np.ndarray,
    denom: float,
    first: int,
    messages: np.ndarray,
    d: int = 1,
) -> np.ndarray:
    r"""Every shared-feature MH flip of every demo; edits ``features`` (N, K) in place.

    Demos in ``order``; for demo ``i`` each skill ``k >= first`` owned by ``m = m_{-i,k} > 0``
    other demos is proposed in skill order (never the demo's last skill), :math:`f_{ik} \to
    1 - f_{ik}`, and accepted when :math:`\log u_{ik} < \pm\log\frac{\text{denom} - m}{m} +
    \Delta \log p(y^{(i)} | F, \theta, \eta)` (``+`` for 1 -> 0), each candidate's
    likelihood by one :func:`scaled_pass`, stopped as soon as its bound (the largest log
    density among the candidate's skills at every step, :func:`flip_bound`) shows that it
    cannot be accepted: the decisions, and so the results, are those of full passes.

    Parameters
    ----------
    lik, shift, log_lik : :func:`scaled_likelihoods` and the log densities, all rows.
    offsets : (N + 1,) demo ``i`` is rows ``offsets[i]:offsets[i + 1]``.
    eta : (N, K, K) transition weights. log_u : (N, K) logs of uniforms on (0, 1].
    denom : ``N + c - 1``. first : skills below it are never flipped (known skills).
    messages : (n_rows, >= d max K_i) receives each demo's filtered marginals under its final
        features (states of :func:`expanded_chain` in skill order): the first pass's, or one more
        pass after a flip.
    d : the minimum duration of a run (steps).

    Returns
    -------
    ndarray, shape (N,)
        Each demo's :math:`\log p(y^{(i)} | F_i, \theta, \eta^{(i)})` under its final features.
    """
    N, K = features.shape
    owners = np.zeros(K)
    for i in range(N):
        for k in range(K):
            owners[k] += features[i, k]
    no_messages = np.empty((0, 0))
    demo_ll = np.empty(N)
    bound = np.empty(log_lik.shape[0])
    mant = np.empty((0, 0))
    lev = np.empty((0, 0), dtype=np.int64)
    for i in order:
        r0, r1 = offsets[i], offsets[i + 1]
        rows, scaled, sh, msg = log_lik[r0:r1], lik[r0:r1], shift[r0:r1], messages[r0:r1]
        owned = features[i].copy()
        if d > 1:  # once for all of the demo's passes
            mant, lev = levelled_likelihoods(scaled, rows, sh, np.arange(K))
        ll = forward_scaled(scaled, sh, rows, eta[i], np.flatnonzero(owned), msg, d, mant, lev)
        n = int(owned.sum())
        changed = False
        best, top, second = top_two(rows, owned)
        b = bound[: r1 - r0]
        for k in range(first, K):
            m = owners[k] - owned[k]
            if m <= 0 or (owned[k] and n == 1):
                continue
            was = owned[k]
            owned[k] = not was
            log_prior = math.log((denom - m) / m)
            prior_term = log_prior if was else -log_prior
            flip_bound(rows, best, top, second, k, was, b)
            active = np.flatnonzero(owned)
            ll_new = scaled_pass(
                scaled, sh, rows, transition_matrix(eta[i], active), active, no_messages, b,
                ll + log_u[i, k] - prior_term, d, mant, lev,
            )  # fmt: skip
            if log_u[i, k] < prior_term + ll_new - ll:
                ll = ll_new
                n += -1 if was else 1
                changed = True
                best, top, second = top_two(rows, owned)
            else:
                owned[k] = was
        if changed:
            forward_scaled(scaled, sh, rows, eta[i], np.flatnonzero(owned), msg, d, mant, lev)
        for k in range(K):
            owners[k] += owned[k] - features[i, k]
            features[i, k] = owned[k]
        demo_ll[i] = ll
    return demo_ll


def shared_flips_numpy(
    log_lik, offsets, eta, features, order, log_u, denom, first, d=1
) -> np.ndarray:
    """NumPy reference of :func:`shared_flips`: one candidate at a time, log-sum-exp passes
    (no messages)."""
    N, K = features.shape
    demo_ll = np.empty(N)
    for i in order:
        rows = log_lik[offsets[i] : offsets[i + 1]]
        owned = features[i].copy()
        m_other = features.sum(axis=0) - owned
        ll = forward_log_likelihood_numpy(rows, eta[i], np.flatnonzero(owned), d)
        for k in range(first, K):
            m = m_other[k]
            if m <= 0 or (owned[k] and owned.sum() == 1):
                continue
            was = bool(owned[k])
            owned[k] = not was
            ll_new = forward_log_likelihood_numpy(rows, eta[i], np.flatnonzero(owned), d)
            log_prior = np.log((denom - m) / m)
            if log_u[i, k] < (log_prior if was else -log_prior) + ll_new - ll:
                ll = ll_new
            else:
                owned[k] = was
        features[i] = owned
        demo_ll[i] = ll
    return demo_ll


# -- backward sampling -------------------------------------------------------------------------
@_jit
def backward_sample(alpha: np.ndarray, trans: np.ndarray, u: np.ndarray, d: int = 1) -> np.ndarray:
    """Draw :math:`z_{1:T} \\sim p(z | y)` backwards from the filtered marginals.

    :math:`s_T \\sim \\hat\\alpha_T`, then :math:`p(s_t = j | s_{t+1}, y_{1:t}) \\propto
    \\hat\\alpha_t(j) Q_{j s_{t+1}}` over the states ``s`` of :func:`expanded_chain` (with ``d = 1``
    the skills and ``Q = P``); returns their skills. With ``d = 1`` ``alpha`` is (T, K) (extra
    columns are ignored: ``K = trans.shape[0]``); with ``d > 1`` its rows are what
    :func:`scaled_pass` stores: ``K d`` mantissas, then their levels.
    ``u`` are ``T`` uniforms in [0, 1); a draw is the first state whose cumulative weight
    exceeds ``u_t`` times the total, among the states that can precede ``s_{t+1}`` (a run
    shorter than ``d`` has one: its own previous step).
    """
    T = alpha.shape[0]
    K = trans.shape[0]
    S = K * d
    last = d - 1
    z = np.empty(T, dtype=np.int64)
    w = np.zeros(S)
    state = 0
    for t in range(T - 1, -1, -1):
        if d == 1:
            lo, hi = 0, K
            for j in range(K):
                w[j] = alpha[t, j] if t == T - 1 else alpha[t, j] * trans[j, state]
        else:
            b, r = state // d, state % d
            row = alpha[t]
            if t == T - 1:  # any state
                lo, hi, step = 0, S, 1
            elif r == 0:  # entered b: came from another skill's d-step state
                lo, hi, step = last, S, d
            elif r < last:  # inside the first d steps of the run: one step shorter
                lo, hi, step = state - 1, state, 1
            else:  # at run length d or more: one step shorter, or stayed
                lo, hi, step = state - 1, state + 1, 1
            top = _NO_LEVEL
            for j in range(lo, hi, step):
                if row[j] > 0.0 and row[S + j] > top and not (t < T - 1 and r == 0 and j // d == b):
                    top = int(row[S + j])
            for j in range(lo, hi):
                w[j] = 0.0
            for j in range(lo, hi, step):
                if row[j] > 0.0 and top != _NO_LEVEL:
                    w[j] = _down(row[j], top - int(row[S + j]))
            if t < T - 1:
                if r == 0:
                    for a in range(K):
                        w[a * d + last] = 0.0 if a == b else w[a * d + last] * trans[a, b]
                elif r == last:
                    w[state] *= trans[b, b]
                elif r < last:
                    w[lo] = 1.0
        total = 0.0
        for j in range(lo, hi):
            total += w[j]
        target = u[t] * total
        acc = 0.0
        pick = hi - 1
        for j in range(lo, hi):
            acc += w[j]
            if acc > target:
                pick = j
                break
        state = pick
        z[t] = state // d
    return z


@_jit
def backward_samples(
    messages: np.ndarray,
    eta: np.ndarray,
    features: np.ndarray,
    offsets: np.ndarray,
    u: np.ndarray,
    d: int = 1,
) -> np.ndarray:
    """:func:`backward_sample` of every demo, in skill indices: ``(n_steps,)``.

    ``messages`` (n_steps, >= d K_i) are each demo's filtered marginals under its features
    ``features[i]`` and weights ``eta[i]`` (N, K, K); ``u`` one uniform per step.
    """
    N = features.shape[0]
    z = np.empty(offsets[N], dtype=np.int64)
    for i in range(N):
        r0, r1 = offsets[i], offsets[i + 1]
        active = np.flatnonzero(features[i])
        local = backward_sample(messages[r0:r1], transition_matrix(eta[i], active), u[r0:r1], d)
        for t in range(r1 - r0):
            z[r0 + t] = active[local[t]]
    return z


def backward_sample_numpy(
    alpha: np.ndarray, trans: np.ndarray, u: np.ndarray, d: int = 1
) -> np.ndarray:
    """NumPy reference of :func:`backward_sample`: the plain backward draw over
    :func:`expanded_chain`'s states (with ``d > 1`` in logarithms, from the rows' mantissas
    and levels as :func:`scaled_pass` stores them)."""
    T = alpha.shape[0]
    K = trans.shape[0]
    if d == 1:
        alpha = alpha[:, :K]
        z = np.empty(T, dtype=np.int64)
        for t in range(T - 1, -1, -1):
            w = alpha[t] if t == T - 1 else alpha[t] * trans[:, z[t + 1]]
            c = np.cumsum(w)
            z[t] = min(int(np.searchsorted(c, u[t] * c[-1], side="right")), K - 1)
        return z
    Q, _ = expanded_chain(trans, d)
    S = K * d
    levels = alpha[:, S : 2 * S]
    with np.errstate(divide="ignore"):
        log_mass = np.log(alpha[:, :S]) + levels * (_LEVEL * np.log(2.0))
        log_Q = np.log(Q)
    states = np.empty(T, dtype=np.int64)
    for t in range(T - 1, -1, -1):
        lw = log_mass[t] if t == T - 1 else log_mass[t] + log_Q[:, states[t + 1]]
        c = np.cumsum(np.exp(lw - lw.max()))
        states[t] = min(int(np.searchsorted(c, u[t] * c[-1], side="right")), S - 1)
    return states // d
