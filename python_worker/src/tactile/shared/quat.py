"""Quaternions in MuJoCo's order (w, x, y, z), batched over leading axes: the one place the worker
multiplies, compares, draws and applies rotations. ``mul``, ``conj``, ``relative`` and
``angle_between`` take numpy arrays or torch tensors (the task's per-step logic runs on both); the
rest is numpy."""

from __future__ import annotations

import numpy as np

from tactile.shared.xp import Array, minimum, ns


def mul(a: Array, b: Array) -> Array:
    """Hamilton product ``a ⊗ b`` (numpy arrays or torch tensors, see ``tactile.shared.xp``)."""
    xp = ns(a, b)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return xp.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        -1,
    )


def conj(q: Array) -> Array:
    return ns(q).concatenate([q[..., 0:1], -q[..., 1:4]], axis=-1)


def normalize(q: np.ndarray) -> np.ndarray:
    """Unit quaternions (a zero row stays zero)."""
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    return q / np.where(n > 0, n, 1.0)


def relative(q_obj: Array, q_goal: Array) -> Array:
    """``q_obj ⊗ conj(q_goal)`` (IsaacGymEnvs' relative orientation, here in wxyz)."""
    return mul(q_obj, conj(q_goal))


def angle_between(q_obj: Array, q_goal: Array) -> Array:
    """Angle between two orientations in [0, pi], double-cover safe:
    ``2 asin(min(1, |xyz of q_obj ⊗ conj(q_goal)|))`` (IsaacGymEnvs). Inputs need not be unit."""
    xp = ns(q_obj, q_goal)
    v = relative(q_obj, q_goal)
    sq = xp.square(v)
    s = xp.sqrt((sq[..., 1] + sq[..., 2] + sq[..., 3]) / (sq[..., 0] + sq[..., 1] + sq[..., 2] + sq[..., 3]))
    return 2.0 * xp.arcsin(minimum(s, 1.0))


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations by ``angle`` about unit ``axis`` ``[..., 3]``."""
    half = 0.5 * np.asarray(angle)[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def uniform(rng: np.random.Generator, n: int) -> np.ndarray:
    """``[n, 4]`` orientations uniform on SO(3) (normalised Gaussian 4-vectors), w >= 0."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 0] < 0] *= -1
    return q


def near(rng: np.random.Generator, q: np.ndarray, angle_range: tuple[float, float] | list[float]) -> np.ndarray:
    """``q`` ``[4]`` turned by an angle ``U(angle_range)`` about a uniformly random axis (the
    rotation error to ``q`` of the result is that angle), w >= 0."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    out = mul(from_axis_angle(axis, np.asarray(rng.uniform(angle_range[0], angle_range[1]))), q)
    return out if out[0] >= 0 else -out


def about(rng: np.random.Generator, q: np.ndarray, axis: np.ndarray, angle_range: tuple[float, float] | list[float]) -> np.ndarray:
    """``q`` ``[4]`` turned by an angle ``U(angle_range)`` about the fixed unit ``axis`` (world frame), w >= 0."""
    out = mul(from_axis_angle(np.asarray(axis, float), np.asarray(rng.uniform(angle_range[0], angle_range[1]))), q)
    return out if out[0] >= 0 else -out


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices ``[..., 3, 3]`` of quaternions ``[..., 4]`` (normalised first)."""
    w, x, y, z = np.moveaxis(normalize(q), -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Vectors ``v[..., 3]`` rotated by unit quaternions ``q[..., 4]``."""
    u, w = q[..., 1:4], q[..., 0:1]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)
