"""Running one or several DMP rollouts to their goals.

A *rollout* integrates a batch of plans forward on the output grid ``t_k = k dt``. Two ways of
ending a plan (``arrival``):

- ``"blend"`` (default), :func:`run_to_goal`: integrate to the first sample with ``t >= τ``,
  then the goal-reaching phase of :mod:`demoskill.dmp.arrival` takes the plan from its state
  there to rest exactly at the goal;
- ``"spring"`` (the paper), :func:`run_until_converged`: integrate until the first sample with
  ``t >= τ`` where every distance to the goal is within its threshold, or the hard cap
  ``max_duration``.

Several rollouts (position, orientation, gripper of a pose) share one clock and one end, so
their samples line up.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from demoskill.dmp.arrival import arrival_steps, quintic_samples
from demoskill.dmp.degenerate import warn
from demoskill.dmp.trajectory import Trajectory
from demoskill.exceptions import DMPError

#: Most output samples (summed over a batch) a plan may need before its convergence can be
#: checked; a smaller ``dt`` would allocate gigabytes (and be killed) instead of failing.
MAX_PLAN_SAMPLES = 2_000_000
#: Most integration steps (sub-steps of the output grid, summed over a batch) up to ``τ``: a
#: ``τ`` far shorter than ``dt``, or a very stiff orientation DMP, sub-steps every output
#: sample so finely that the arrays of one ``advance`` would need gigabytes.
MAX_INTEGRATION_STEPS = 4 * MAX_PLAN_SAMPLES


#: The ways a plan may end (see the module).
ARRIVALS = ("blend", "spring")


class Rollout(Protocol):
    """What the runners need from a batch of plans of one DMP.

    The goal-reaching phase works in *error coordinates* ``e`` (``x - g`` for a position, the
    rotation vector from the goal for an orientation), in which the goal is ``e = 0``.
    """

    thresholds: np.ndarray  # (B, k) allowed distance to the goal per distance column
    peak_speed: np.ndarray  # (B,) largest ‖ė‖ so far
    peak_acceleration: np.ndarray  # (B,) largest ‖ë‖ so far

    def initial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations ``(B, d)`` at ``t = 0``."""

    def advance(self, n_out: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The next ``n_out`` output samples, each ``(n_out, B, d)``."""

    def distances(self, positions: np.ndarray) -> np.ndarray:
        """Distances ``(n, B, k)`` of positions ``(n, B, d)`` to the goal."""

    def error_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``e, ė, ë`` ``(B, k)`` at the last sample advanced to."""

    def from_error(
        self, e: np.ndarray, e_dot: np.ndarray, e_ddot: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations ``(n, B, d)`` of error states ``(n, B, k)``."""


def run_to_goal(
    rollouts: list[Rollout],
    tau: float,
    dt: float,
    channels: tuple[str, ...] | None = None,
) -> list[Trajectory]:
    """Integrate to the first sample with ``t >= τ``, then arrive at rest at the goal.

    The goal-reaching phase lasts the largest number of steps any rollout of a plan needs
    (:func:`~demoskill.dmp.arrival.arrival_steps`, at most ``τ``), so the parts of a pose end
    together; each part follows its own quintic over that common duration.

    Raises
    ------
    DMPError
        When reaching ``τ`` takes more than :data:`MAX_PLAN_SAMPLES` samples over the batch.
    """
    k_tau = max(1, math.ceil(tau / dt - 1e-9))
    n_batch = rollouts[0].thresholds.shape[0]
    _check_size(k_tau, n_batch, dt, tau)
    chunks = [_parts(r.initial()) for r in rollouts]
    for r, store in zip(rollouts, chunks, strict=True):
        for column, value in zip(store, r.advance(k_tau), strict=True):
            column.append(value)
    states = [r.error_state() for r in rollouts]
    steps = np.ones(n_batch, dtype=int)
    for r, (e, e_dot, e_ddot) in zip(rollouts, states, strict=True):
        need = arrival_steps(e, e_dot, e_ddot, r.peak_speed, r.peak_acceleration, dt, k_tau)
        steps = np.maximum(steps, need)
    grid = dt * np.arange(1, steps.max() + 1)
    for r, store, (e, e_dot, e_ddot) in zip(rollouts, chunks, states, strict=True):
        phase = r.from_error(*quintic_samples(e, e_dot, e_ddot, steps * dt, grid))
        for column, value in zip(store, phase, strict=True):
            column.append(value)
    joined = [[np.concatenate(column, axis=0) for column in store] for store in chunks]
    out = []
    for b in range(n_batch):
        end = k_tau + int(steps[b])
        pieces = [
            np.concatenate([column[: end + 1, b] for column in store], axis=1)
            for store in zip(*joined, strict=True)
        ]
        out.append(
            Trajectory(
                times=np.arange(end + 1) * dt,
                positions=pieces[0],
                velocities=pieces[1],
                accelerations=pieces[2],
                converged=True,
                channels=channels,
            )
        )
    return out


def _check_size(k_tau: int, n_batch: int, dt: float, tau: float) -> None:
    if (k_tau + 1) * n_batch > MAX_PLAN_SAMPLES:
        raise DMPError(
            f"dt={dt:.3g} s is too small for tau={tau:.4g} s: {n_batch} plan(s) of at least "
            f"{k_tau + 1} samples exceed {MAX_PLAN_SAMPLES} samples; use a larger dt"
        )


def check_substeps(n_sub: int, n_batch: int, tau: float, dt: float) -> None:
    """Raise :class:`DMPError` when ``n_sub`` sub-steps per output sample (more than one) make
    more than :data:`MAX_INTEGRATION_STEPS` integration steps up to ``τ`` over the batch.

    Called by a rollout before it builds its step matrices (so a ``τ`` whose square
    underflows never reaches a division); a plan of one step per sample is bounded by
    :data:`MAX_PLAN_SAMPLES` in the runners.
    """
    if n_sub <= 1:
        return
    total = max(1, math.ceil(tau / dt - 1e-9)) * n_sub * n_batch
    if total > MAX_INTEGRATION_STEPS:
        raise DMPError(
            f"tau={tau:.4g} s at dt={dt:.3g} s needs {float(n_sub):.3g} integration sub-steps "
            f"per sample ({float(total):.3g} for {n_batch} plan(s) up to tau), more than "
            f"{MAX_INTEGRATION_STEPS}: a tau far shorter than dt, or a DMP this stiff, cannot "
            "be integrated"
        )


def run_until_converged(
    rollouts: list[Rollout],
    tau: float,
    dt: float,
    max_duration: float,
    channels: tuple[str, ...] | None = None,
) -> list[Trajectory]:
    """Advance ``rollouts`` together; one :class:`Trajectory` per batch item.

    Each trajectory ends at its first sample with ``t >= τ`` and every distance within its
    threshold; an item that is not there by ``max_duration`` ends at the cap, is marked
    ``converged=False`` and a :class:`DMPWarning` says how far it was.

    Raises
    ------
    DMPError
        When reaching ``τ`` alone takes more than :data:`MAX_PLAN_SAMPLES` samples over the
        batch (a ``dt`` far too small for ``τ``).
    """
    n_cap = max(1, math.floor(max_duration / dt + 1e-9))
    k_tau = min(n_cap, math.ceil(tau / dt - 1e-9))
    n_batch = rollouts[0].thresholds.shape[0]
    _check_size(k_tau, n_batch, dt, tau)
    chunks = [_parts(r.initial()) for r in rollouts]
    first = np.full(n_batch, -1)
    n_done = 0
    size = max(1, k_tau)
    last_far = None
    while n_done < n_cap and np.any(first < 0):
        size = min(size, n_cap - n_done)
        parts = [r.advance(size) for r in rollouts]
        within = np.ones((size, n_batch), dtype=bool)
        far = []
        for r, (pos, vel, acc), store in zip(rollouts, parts, chunks, strict=True):
            dist = r.distances(pos)
            within &= np.all(dist <= r.thresholds[None], axis=2)
            far.append(dist[-1] / np.maximum(r.thresholds, 1e-300))
            for column, value in zip(store, (pos, vel, acc), strict=True):
                column.append(value)
        last_far = np.concatenate(far, axis=1)
        steps = n_done + 1 + np.arange(size)
        within &= (steps >= k_tau)[:, None]
        for b in np.flatnonzero(first < 0):
            hits = np.flatnonzero(within[:, b])
            if hits.size:
                first[b] = steps[hits[0]]
        n_done += size
        size = max(1, math.ceil(0.25 * tau / dt))
    joined = [[np.concatenate(column, axis=0) for column in store] for store in chunks]
    out = []
    for b in range(n_batch):
        end = first[b] if first[b] >= 0 else n_done
        if first[b] < 0:
            worst = float(np.max(last_far[b]))
            warn(
                f"plan {b} did not reach the goal within max_duration={max_duration:.4g} s "
                f"(tau={tau:.4g} s): still {worst:.3g} thresholds away; returned up to the cap"
            )
        pieces = [
            np.concatenate([column[: end + 1, b] for column in store], axis=1)
            for store in zip(*joined, strict=True)
        ]
        out.append(
            Trajectory(
                times=np.arange(end + 1) * dt,
                positions=pieces[0],
                velocities=pieces[1],
                accelerations=pieces[2],
                converged=bool(first[b] >= 0),
                channels=channels,
            )
        )
    return out


def _parts(initial: tuple[np.ndarray, np.ndarray, np.ndarray]) -> list[list[np.ndarray]]:
    return [[value[None]] for value in initial]
