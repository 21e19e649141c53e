"""Batched quaternion helpers (wxyz, the MuJoCo convention) in torch, plus one numpy sampler.

Hand-written because the operations are five one-liners on the last dimension; pulling in a
rotation library for them would add a dependency and a conversion at every call.
"""

from __future__ import annotations

import math  # noqa: F401  (the docstring examples use it)

import numpy as np
import torch

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def quat_mul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``) over the last dimension."""
    aw, ax, ay, az = a.unbind(-1)
    bw, bx, by, bz = b.unbind(-1)
    return torch.stack(
        (
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ),
        dim=-1,
    )


def quat_from_axis_angle(axis: str | torch.Tensor, angle: torch.Tensor) -> torch.Tensor:
    """Quaternion of a rotation by ``angle`` (rad, any shape) about a unit ``axis``.

    Examples:
        >>> q = quat_from_axis_angle("z", torch.tensor(math.pi / 2))
        >>> [round(v, 4) for v in q.tolist()]
        [0.7071, 0.0, 0.0, 0.7071]
    """
    angle = torch.as_tensor(angle, dtype=torch.float32)
    if isinstance(axis, str):
        axis = torch.tensor(AXES[axis], dtype=angle.dtype, device=angle.device)
    half = angle.unsqueeze(-1) / 2
    return torch.cat((half.cos(), half.sin() * axis), dim=-1)


def quat_conj(q: torch.Tensor) -> torch.Tensor:
    """The conjugate (the inverse of a unit quaternion): ``quat_mul(q, quat_conj(q))`` is the identity.

    Examples:
        >>> quat_conj(torch.tensor([0.5, 0.5, -0.5, 0.5])).tolist()
        [0.5, -0.5, 0.5, -0.5]
    """
    return q * torch.tensor([1.0, -1.0, -1.0, -1.0], dtype=q.dtype, device=q.device)


def twist_angle(q: torch.Tensor, axis: str | torch.Tensor) -> torch.Tensor:
    """The signed angle (rad, in [-pi, pi]) of the rotation ``q`` about the unit ``axis``: the twist
    of its swing-twist decomposition, ``2 atan2(v . axis, w)`` with ``w >= 0``. For a rotation about
    ``axis`` itself it is that rotation's angle; a tilt off the axis adds nothing.

    Examples:
        >>> round(float(twist_angle(quat_from_axis_angle("z", torch.tensor(-2.0)), "z")), 4)
        -2.0
        >>> round(float(twist_angle(quat_from_axis_angle("x", torch.tensor(1.0)), "z")), 4)
        0.0
    """
    q = canonical(q)
    if isinstance(axis, str):
        axis = torch.tensor(AXES[axis], dtype=q.dtype, device=q.device)
    return 2 * torch.atan2((q[..., 1:] * axis).sum(-1), q[..., 0])


def swing_angle(q: torch.Tensor, axis: str) -> torch.Tensor:
    """The angle (rad, in [0, pi]) of the rotation ``q`` off ``axis``: the swing of its swing-twist
    decomposition, what is left after its twist about ``axis`` (rotate's ``tilt`` and ``off_axis``).

    Examples:
        >>> tilted = quat_mul(quat_from_axis_angle("x", torch.tensor(0.2)), quat_from_axis_angle("z", torch.tensor(1.0)))
        >>> round(float(swing_angle(tilted, "z")), 4), round(float(swing_angle(quat_from_axis_angle("z", torch.tensor(2.0)), "z")), 4)
        (0.2, 0.0)
    """
    return quat_angle(q, quat_from_axis_angle(axis, twist_angle(q, axis)))


def quat_angle(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Geodesic angle (rad, in [0, pi]) between the orientations ``a`` and ``b``; ``q`` and ``-q`` agree.

    Examples:
        >>> q = torch.tensor([1.0, 0.0, 0.0, 0.0])
        >>> float(quat_angle(q, -q))
        0.0
        >>> round(float(quat_angle(q, quat_from_axis_angle("x", torch.tensor(1.0)))), 4)
        1.0
    """
    dot = (a * b).sum(-1).abs().clamp(max=1.0)
    return 2 * torch.acos(dot)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices [..., 3, 3] of unit quaternions [..., 4] (wxyz); ``q`` and ``-q`` give the same.

    Examples:
        >>> quat_to_matrix(quat_from_axis_angle("z", torch.tensor(math.pi / 2))).round(decimals=6)
        tensor([[ 0., -1.,  0.],
                [ 1.,  0.,  0.],
                [ 0.,  0.,  1.]])
    """
    w, x, y, z = q.unbind(-1)
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return torch.stack([torch.stack(r, -1) for r in rows], -2)


def canonical(q: torch.Tensor) -> torch.Tensor:
    """Unit quaternion with its sign chosen so that ``w >= 0`` (``q`` and ``-q`` are one orientation)."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return torch.where(q[..., :1] < 0, -q, q)


def euler_xyz_to_quat(euler: np.ndarray) -> np.ndarray:
    """Quaternion (wxyz) of extrinsic rotations about x, then y, then z by ``euler`` (rad)."""
    hx, hy, hz = (np.asarray(euler, dtype=np.float64) / 2).T
    cx, sx, cy, sy, cz, sz = np.cos(hx), np.sin(hx), np.cos(hy), np.sin(hy), np.cos(hz), np.sin(hz)
    return np.stack(
        (
            cz * cy * cx + sz * sy * sx,
            cz * cy * sx - sz * sy * cx,
            cz * sy * cx + sz * cy * sx,
            sz * cy * cx - cz * sy * sx,
        ),
        axis=-1,
    )


def quat_mul_np(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """numpy twin of :func:`quat_mul` for the reset samplers, which draw from numpy generators."""
    return quat_mul(torch.from_numpy(np.asarray(a, np.float64)), torch.from_numpy(np.asarray(b, np.float64))).numpy()


__all__ = [
    "swing_angle",
    "AXES",
    "canonical",
    "euler_xyz_to_quat",
    "quat_angle",
    "quat_from_axis_angle",
    "quat_mul",
    "quat_mul_np",
]
