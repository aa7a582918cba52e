"""Unit quaternions, scalar first, Hamilton product; ``q`` maps the body frame to the inertial
one as a rotation operator (``v_N = q (x) v_B (x) q*``), so ``q' = 1/2 q (x) (0, omega)``."""

from __future__ import annotations

import numpy as np

__all__ = ["qmul", "qconj", "from_axis_angle", "to_matrix", "rotation_vector", "angle"]


def qmul(a, b) -> np.ndarray:
    """Hamilton product ``a (x) b`` (broadcast over leading axes)."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    a0, a1, a2, a3 = np.moveaxis(a, -1, 0)
    b0, b1, b2, b3 = np.moveaxis(b, -1, 0)
    return np.stack([a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
                     a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
                     a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
                     a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0], axis=-1)


def qconj(q) -> np.ndarray:
    q = np.array(q, float)
    q[..., 1:] *= -1.0
    return q


def from_axis_angle(axis, angle) -> np.ndarray:
    """``(cos(angle/2), sin(angle/2) e)`` for a unit ``axis`` (angle may be an array)."""
    e = np.asarray(axis, float)
    e = e / np.linalg.norm(e)
    a = np.asarray(angle, float)[..., None]
    return np.concatenate([np.cos(a / 2), np.sin(a / 2) * e], axis=-1)


def to_matrix(q) -> np.ndarray:
    """``R(q)`` with ``v_N = R v_B`` (broadcast over leading axes)."""
    q = np.asarray(q, float)
    q0, q1, q2, q3 = np.moveaxis(q, -1, 0)
    R = np.stack([1 - 2 * (q2 ** 2 + q3 ** 2), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2),
                  2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 ** 2 + q3 ** 2), 2 * (q2 * q3 - q0 * q1),
                  2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 ** 2 + q2 ** 2)],
                 axis=-1)
    return R.reshape(q.shape[:-1] + (3, 3))


def rotation_vector(q) -> np.ndarray:
    """The rotation vector (angle in [0, pi] times the unit axis) of ``q`` (shortest way)."""
    q = np.asarray(q, float)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    vn = np.linalg.norm(v, axis=-1, keepdims=True)
    f = np.where(vn > 0, 2.0 * np.arctan2(vn, q[..., :1]) / np.where(vn > 0, vn, 1.0), 2.0)
    return f * v


def angle(q) -> np.ndarray:
    """Rotation angle of ``q`` in [0, pi]."""
    q = np.asarray(q, float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))
