"""Quaternion helpers (x y z w order) on top of :mod:`scipy.spatial.transform`.

Names follow pytransform3d's ``<target>_from_<source>`` convention. MuJoCo stores quaternions
w x y z; convert only at that boundary with :func:`quaternion_wxyz_from_xyzw` and
:func:`quaternion_xyzw_from_wxyz`.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def quaternion_wxyz_from_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder quaternion(s) ``(..., 4)`` from x y z w to w x y z (MuJoCo order)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:4], q[..., :3]], axis=-1)


def quaternion_xyzw_from_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder quaternion(s) ``(..., 4)`` from w x y z (MuJoCo order) to x y z w."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 1:4], q[..., 0:1]], axis=-1)


def make_quaternions_continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along a quaternion sequence ``(n, 4)`` so neighbours have a positive dot.

    ``q`` and ``-q`` are the same rotation; without this a component-wise filter or DMP sees a
    jump wherever the recording flipped sign.
    """
    q = np.array(q, dtype=float, copy=True)
    for t in range(1, len(q)):
        if np.dot(q[t - 1], q[t]) < 0.0:
            q[t] = -q[t]
    return q


def normalize_quaternions(q: np.ndarray) -> np.ndarray:
    """Quaternion(s) ``(..., 4)`` scaled to unit norm."""
    q = np.asarray(q, dtype=float)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def slerp_quaternions(times: np.ndarray, q: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of a quaternion sequence at ``new_times``.

    Parameters
    ----------
    times : (n,) strictly increasing sample times.
    q : (n, 4) unit quaternions, x y z w.
    new_times : (m,) query times inside ``[times[0], times[-1]]``.

    Returns
    -------
    (m, 4) unit quaternions, sign-continuous with the input (the short way between samples).
    """
    rotations = Rotation.from_quat(np.asarray(q, dtype=float))
    out = Slerp(np.asarray(times, dtype=float), rotations)(np.asarray(new_times, dtype=float))
    result = out.as_quat()
    # Keep the hemisphere of the input sequence so the output is continuous with it.
    ref = np.asarray(q, dtype=float)[np.clip(np.searchsorted(times, new_times), 0, len(q) - 1)]
    flip = np.sum(result * ref, axis=1) < 0
    result[flip] *= -1
    return result


def quaternion_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p ⊗ q`` of quaternions ``(..., 4)`` in x y z w order."""
    p = np.asarray(p, dtype=float)
    q = np.asarray(q, dtype=float)
    px, py, pz, pw = np.moveaxis(p, -1, 0)
    qx, qy, qz, qw = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
            pw * qw - px * qx - py * qy - pz * qz,
        ],
        axis=-1,
    )


def quaternion_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse of a unit quaternion), x y z w."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([-q[..., :3], q[..., 3:4]], axis=-1)


def quaternion_log(q: np.ndarray) -> np.ndarray:
    """Logarithmic map of unit quaternion(s) ``(..., 4)`` to ``(..., 3)``: half the rotation vector.

    .. math:: \\log(q) = \\frac{\\arccos(w)}{\\lVert v \\rVert} v \\quad (q = (v, w))
    """
    q = np.asarray(q, dtype=float)
    v = q[..., :3]
    w = np.clip(q[..., 3], -1.0, 1.0)
    norm_v = np.linalg.norm(v, axis=-1)
    angle = np.arctan2(norm_v, w)
    scale = np.where(norm_v > 1e-12, angle / np.maximum(norm_v, 1e-300), 1.0)
    return v * scale[..., None]


def quaternion_exp(r: np.ndarray) -> np.ndarray:
    """Exponential map ``(..., 3) -> (..., 4)``, the inverse of :func:`quaternion_log`.

    .. math:: \\exp(r) = (\\sin\\lVert r\\rVert \\, r / \\lVert r\\rVert, \\cos\\lVert r\\rVert)
    """
    r = np.asarray(r, dtype=float)
    norm_r = np.linalg.norm(r, axis=-1)
    scale = np.where(norm_r > 1e-12, np.sin(norm_r) / np.maximum(norm_r, 1e-300), 1.0)
    return np.concatenate([r * scale[..., None], np.cos(norm_r)[..., None]], axis=-1)


def rotation_matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrix ``(..., 3, 3)`` of unit quaternion(s) x y z w."""
    return Rotation.from_quat(np.asarray(q, dtype=float)).as_matrix()


def quaternion_from_rotation_matrix(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion(s) x y z w of rotation matrix(ces) ``(..., 3, 3)``."""
    return Rotation.from_matrix(np.asarray(matrix, dtype=float)).as_quat()
