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


def forward_filter_numpy(log_lik: np.ndarray, trans: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NumPy reference of :func:`forward_filter` (log-sum-exp recursion, then normalised)."""
    from scipy.special import logsumexp

    T, K = log_lik.shape
    log_trans = np.log(trans)
    log_alpha = np.empty((T, K))  # unnormalised log p(y_{1:t}, z_t)
    log_alpha[0] = -np.log(K) + log_lik[0]
    for t in range(1, T):
        log_alpha[t] = logsumexp(log_alpha[t - 1][:, None] + log_trans, axis=0) + log_lik[t]
    log_evidence = logsumexp(log_alpha, axis=1)
    alpha = np.exp(log_alpha - log_evidence[:, None])
    log_norm = np.diff(np.concatenate([[0.0], log_evidence]))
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
def forward_log_likelihood(log_lik: np.ndarray, eta: np.ndarray, active: np.ndarray) -> float:
    """:math:`\\log p(y^{(i)} | F, \\theta, \\eta)` over the active skills, z marginalised.

    Parameters
    ----------
    log_lik : (T, K) the demo's rows of the likelihood matrix (all skills).
    eta : (K, K) the demo's transition weights. active : (K_i,) skill indices.
    """
    T = log_lik.shape[0]
    Ka = active.shape[0]
    P = transition_matrix(eta, active)
    prev = np.empty(Ka)
    cur = np.empty(Ka)
    total_log = 0.0
    for t in range(T):
        m = log_lik[t, active[0]]
        for a in range(1, Ka):
            v = log_lik[t, active[a]]
            if v > m:
                m = v
        total = 0.0
        for b in range(Ka):
            if t == 0:
                pred = 1.0 / Ka
            else:
                pred = 0.0
                for a in range(Ka):
                    pred += prev[a] * P[a, b]
            cur[b] = pred * math.exp(log_lik[t, active[b]] - m)
            total += cur[b]
        for b in range(Ka):
            prev[b] = cur[b] / total
        total_log += math.log(total) + m
    return total_log


def forward_log_likelihood_numpy(log_lik: np.ndarray, eta: np.ndarray, active: np.ndarray) -> float:
    """NumPy reference of :func:`forward_log_likelihood`."""
    sub = eta[np.ix_(active, active)]
    trans = sub / sub.sum(axis=1, keepdims=True)
    _, log_norm = forward_filter_numpy(log_lik[:, active], trans)
    return float(log_norm.sum())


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
) -> float:
    """:func:`forward_log_likelihood` from :func:`scaled_likelihoods` of the demo's rows.

    One reciprocal and no logarithm per step: the normalisers' running product is folded
    into the log sum only when it nears underflow. If ``messages`` has rows, the filtered
    marginals go to ``messages[:, :K_i]`` (for FFBS).
    """
    P = transition_matrix(eta, active)
    return scaled_pass(lik, shift, log_lik, P, active, messages, np.empty(0), -np.inf)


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
) -> float:
    r"""The recursion of :func:`forward_scaled` with the transition matrix ``P`` given,
    optionally cut short when its result cannot reach ``threshold``.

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
    messages : (n_rows, >= max K_i) receives each demo's filtered marginals under its final
        features (columns in skill order): the first pass's, or one more pass after a flip.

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
    for i in order:
        r0, r1 = offsets[i], offsets[i + 1]
        rows, scaled, sh, msg = log_lik[r0:r1], lik[r0:r1], shift[r0:r1], messages[r0:r1]
        owned = features[i].copy()
        ll = forward_scaled(scaled, sh, rows, eta[i], np.flatnonzero(owned), msg)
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
                ll + log_u[i, k] - prior_term,
            )  # fmt: skip
            if log_u[i, k] < prior_term + ll_new - ll:
                ll = ll_new
                n += -1 if was else 1
                changed = True
                best, top, second = top_two(rows, owned)
            else:
                owned[k] = was
        if changed:
            forward_scaled(scaled, sh, rows, eta[i], np.flatnonzero(owned), msg)
        for k in range(K):
            owners[k] += owned[k] - features[i, k]
            features[i, k] = owned[k]
        demo_ll[i] = ll
    return demo_ll


def shared_flips_numpy(log_lik, offsets, eta, features, order, log_u, denom, first) -> np.ndarray:
    """NumPy reference of :func:`shared_flips`: one candidate at a time, log-sum-exp passes
    (no messages)."""
    N, K = features.shape
    demo_ll = np.empty(N)
    for i in order:
        rows = log_lik[offsets[i] : offsets[i + 1]]
        owned = features[i].copy()
        m_other = features.sum(axis=0) - owned
        ll = forward_log_likelihood_numpy(rows, eta[i], np.flatnonzero(owned))
        for k in range(first, K):
            m = m_other[k]
            if m <= 0 or (owned[k] and owned.sum() == 1):
                continue
            was = bool(owned[k])
            owned[k] = not was
            ll_new = forward_log_likelihood_numpy(rows, eta[i], np.flatnonzero(owned))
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
def backward_sample(alpha: np.ndarray, trans: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Draw :math:`z_{1:T} \\sim p(z | y)` backwards from the filtered marginals.

    :math:`z_T \\sim \\hat\\alpha_T`, then :math:`p(z_t = j | z_{t+1}, y_{1:t}) \\propto
    \\hat\\alpha_t(j) P_{j z_{t+1}}`. ``alpha`` is (T, K) (extra columns are ignored: only the
    first ``K = trans.shape[0]`` are read); ``u`` are ``T`` uniforms in [0, 1); a draw is the
    first index whose cumulative weight exceeds ``u_t`` times the total.
    """
    T = alpha.shape[0]
    K = trans.shape[0]
    z = np.empty(T, dtype=np.int64)
    w = np.empty(K)
    for t in range(T - 1, -1, -1):
        total = 0.0
        for j in range(K):
            w[j] = alpha[t, j] if t == T - 1 else alpha[t, j] * trans[j, z[t + 1]]
            total += w[j]
        target = u[t] * total
        acc = 0.0
        pick = K - 1
        for j in range(K):
            acc += w[j]
            if acc > target:
                pick = j
                break
        z[t] = pick
    return z


@_jit
def backward_samples(
    messages: np.ndarray, eta: np.ndarray, features: np.ndarray, offsets: np.ndarray, u: np.ndarray
) -> np.ndarray:
    """:func:`backward_sample` of every demo, in skill indices: ``(n_steps,)``.

    ``messages`` (n_steps, >= K_i) are each demo's filtered marginals under its features
    ``features[i]`` and weights ``eta[i]`` (N, K, K); ``u`` one uniform per step.
    """
    N = features.shape[0]
    z = np.empty(offsets[N], dtype=np.int64)
    for i in range(N):
        r0, r1 = offsets[i], offsets[i + 1]
        active = np.flatnonzero(features[i])
        local = backward_sample(messages[r0:r1], transition_matrix(eta[i], active), u[r0:r1])
        for t in range(r1 - r0):
            z[r0 + t] = active[local[t]]
    return z


def backward_sample_numpy(alpha: np.ndarray, trans: np.ndarray, u: np.ndarray) -> np.ndarray:
    """NumPy reference of :func:`backward_sample`."""
    T = alpha.shape[0]
    K = trans.shape[0]
    alpha = alpha[:, :K]
    z = np.empty(T, dtype=np.int64)
    for t in range(T - 1, -1, -1):
        w = alpha[t] if t == T - 1 else alpha[t] * trans[:, z[t + 1]]
        c = np.cumsum(w)
        z[t] = min(int(np.searchsorted(c, u[t] * c[-1], side="right")), K - 1)
    return z
