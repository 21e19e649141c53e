"""The thesis's forward-model loss, eqs. (3.8)-(3.10), as a pure function.

``L = L_pos + beta * L_rot + L_sensors`` with ``beta = 10``:

- ``L_pos``: mean squared error of the predicted object position (mean over the 3 coordinates and
  the batch).
- ``L_rot = min(MAE(q - q_hat), MAE(q + q_hat))`` (eq. 3.9): the mean absolute error over the 4
  quaternion components, the smaller of the two signs **per sample** (q and -q are one
  orientation), then the mean over the batch.
- ``L_sensors`` (eq. 3.10): a per-sensor vector, ``beta/2 (y_hat - y)^2`` where the sensor is
  active (``y > 0``) but predicted off (``y_hat < 1e-3``), plus ``beta/10 y_hat^2`` where it is
  inactive (``y = 0``) but predicted on (``y_hat > 1e-1``), zero elsewhere; its Euclidean norm over
  the sensors per sample ("we take the norm of the loss vector"), then the mean over the batch.

Leading dimensions are batch dimensions; every returned entry is a scalar.
"""

from __future__ import annotations

import torch

ACTIVE_OFF = 1e-3  # eq. (3.10): a prediction below this counts as "off"
INACTIVE_ON = 1e-1  # eq. (3.10): a prediction above this counts as "on"


def forward_model_loss(
    pred_touch: torch.Tensor,
    touch: torch.Tensor,
    pred_pose: torch.Tensor,
    pose: torch.Tensor,
    *,
    beta: float = 10.0,
) -> dict[str, torch.Tensor]:
    """Eqs. (3.8)-(3.10); returns ``loss``, ``pos``, ``rot`` and ``sensors`` (see the module docs).

    Args:
        pred_touch, touch: predicted and true next touch readings [..., 92].
        pred_pose, pose: predicted and true next object pose [..., 7] (xyz, then quaternion wxyz).
        beta: the thesis's scale (10).

    Examples:
        >>> touch = torch.tensor([[0.5, 0.0, 0.0]])
        >>> pose = torch.tensor([[0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0]])
        >>> flipped = torch.cat([pose[:, :3], -pose[:, 3:]], dim=-1)  # -q is the same orientation
        >>> out = forward_model_loss(torch.tensor([[0.0, 0.0, 0.5]]), touch, flipped, pose)
        >>> # sensor 0 missed: 10/2 * 0.5^2 = 1.25; sensor 2 false alarm: 10/10 * 0.5^2 = 0.25
        >>> {k: round(v.item(), 4) for k, v in out.items()}  # norm: sqrt(1.25^2 + 0.25^2)
        {'loss': 1.2748, 'pos': 0.0, 'rot': 0.0, 'sensors': 1.2748}
    """
    if pred_touch.shape != touch.shape or pred_pose.shape != pose.shape:
        raise ValueError(
            f"prediction and target shapes differ: touch {tuple(pred_touch.shape)} vs {tuple(touch.shape)}, "
            f"pose {tuple(pred_pose.shape)} vs {tuple(pose.shape)}"
        )
    if pose.shape[-1] != 7:
        raise ValueError(f"pose must be [..., 7] (xyz then quaternion wxyz); got {tuple(pose.shape)}")
    pos = (pred_pose[..., :3] - pose[..., :3]).pow(2).mean()
    q, q_hat = pose[..., 3:], pred_pose[..., 3:]
    rot = torch.minimum((q - q_hat).abs().mean(-1), (q + q_hat).abs().mean(-1)).mean()
    missed = (touch > 0) & (pred_touch < ACTIVE_OFF)
    false_on = (touch == 0) & (pred_touch > INACTIVE_ON)
    per_sensor = (
        missed * (beta / 2) * (pred_touch - touch).pow(2)
        + false_on * (beta / 10) * pred_touch.pow(2)
    )
    # vector_norm's gradient at 0 (every sensor right) is 0 in torch, not NaN: no floor needed.
    sensors = torch.linalg.vector_norm(per_sensor, dim=-1).mean()
    return {"loss": pos + beta * rot + sensors, "pos": pos, "rot": rot, "sensors": sensors}
