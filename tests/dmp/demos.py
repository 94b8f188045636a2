"""Smooth synthetic demonstrations for the DMP tests (made here, no data files)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def minimum_jerk(u: np.ndarray) -> np.ndarray:
    """``10 u³ - 15 u⁴ + 6 u⁵``: 0 → 1 with zero velocity and acceleration at both ends."""
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def rest_to_rest(
    times: np.ndarray, start: np.ndarray, amplitude: np.ndarray, bumps: np.ndarray
) -> np.ndarray:
    """``x0 + A mj(u) + Σ_k b_k sin²(k π u)``, ``u = t / T``: smooth, at rest at both ends.

    Parameters
    ----------
    times : (n,). start, amplitude : (d,). bumps : (K, d) coefficients of the K bumps.
    """
    u = (times - times[0]) / (times[-1] - times[0])
    k = np.arange(1, bumps.shape[0] + 1)
    wiggle = np.sin(np.pi * np.outer(u, k)) ** 2 @ bumps
    return start + np.outer(minimum_jerk(u), amplitude) + wiggle


def reach(duration: float = 4.0, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """A 3-D reach with a lift: times (n,), positions (n, 3), metres."""
    times = np.linspace(0.0, duration, round(duration * rate) + 1)
    bumps = np.array([[0.0, 0.03, 0.08], [0.02, -0.01, 0.0]])
    positions = rest_to_rest(times, np.array([0.4, -0.1, 0.2]), np.array([0.2, 0.3, -0.1]), bumps)
    return times, positions


def turn(times: np.ndarray) -> np.ndarray:
    """A smooth orientation change of about 80 degrees, (n, 4) x y z w."""
    u = (times - times[0]) / (times[-1] - times[0])
    mj = minimum_jerk(u)
    rotvec = np.c_[0.8 * mj, 0.4 * np.sin(np.pi * u) ** 2, -0.9 * mj]
    base = Rotation.from_quat([0.1, 0.2, 0.3, 0.9])
    return (Rotation.from_rotvec(rotvec) * base).as_quat()


def pose_demo(duration: float = 4.0, rate: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
    """times (n,), values (n, 8) x y z qx qy qz qw gripper (gripper closes 0.08 → 0.01)."""
    times, positions = reach(duration, rate)
    u = times / times[-1]
    gripper = 0.08 - 0.07 * minimum_jerk(u)
    return times, np.c_[positions, turn(times), gripper]


def angle_between(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation angle (rad) between unit quaternions ``(..., 4)``."""
    return (Rotation.from_quat(p) * Rotation.from_quat(q).inv()).magnitude()


def mocap6_segments(root) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The true segments of mocap6 (maximal runs of one human label): (name, times, values)."""
    import itertools

    from demoskill.io import load_demonstrations

    out = []
    for demo in load_demonstrations(root / "demos"):
        labels = np.loadtxt(root / "labels" / f"{demo.name}.dat", dtype=int)
        row = 0
        for k, (_, run) in enumerate(itertools.groupby(labels)):
            n = len(list(run))
            out.append(
                (
                    f"{demo.name} segment {k}",
                    demo.times[row : row + n] - demo.times[row],
                    demo.values[row : row + n],
                )
            )
            row += n
    return out


def random_pose_segment(
    rng: np.random.Generator, rows: int, cut: bool, noise: float = 3e-4
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random pose segment at 10 Hz: times (n,), values (n, 8), true positions (n, 3).

    Position: a reach of up to 0.5 m with one or two smooth bumps; orientation: a turn of up to
    about 1 rad with a bump; gripper: closes 0.08 → 0.01 in the middle. ``cut``: the segment is
    the middle of a longer movement (it starts and ends moving). ``noise`` (m and rad).
    """
    a, b = (0.3, 0.8) if cut else (0.0, 1.0)
    u = a + (b - a) * np.linspace(0.0, 1.0, rows)

    def path(start: np.ndarray, amplitude: np.ndarray, bumps: np.ndarray) -> np.ndarray:
        k = np.arange(1, bumps.shape[0] + 1)
        return (
            start
            + np.outer(minimum_jerk(u), amplitude)
            + np.sin(np.pi * np.outer(u, k)) ** 2 @ bumps
        )

    n_bumps = int(rng.integers(1, 3))
    bumps = rng.uniform(-0.15, 0.15, size=(n_bumps, 3))
    truth = path(rng.normal(scale=0.3, size=3), rng.uniform(-0.5, 0.5, 3), bumps)
    turn_vector = path(np.zeros(3), rng.uniform(-0.8, 0.8, 3), rng.uniform(-0.3, 0.3, (1, 3)))
    rotation = Rotation.from_rotvec(turn_vector + rng.normal(scale=noise, size=(rows, 3)))
    gripper = 0.08 - 0.07 * minimum_jerk(np.clip((u - 0.3) / 0.4, 0.0, 1.0))
    values = np.c_[
        truth + rng.normal(scale=noise, size=truth.shape),
        (rotation * Rotation.from_quat([0.0, 1.0, 0.0, 0.0])).as_quat(),
        gripper,
    ]
    return np.arange(rows) / 10.0, values, truth
