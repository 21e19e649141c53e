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


def forward_model_contact_loss(
    pred_contact: torch.Tensor,
    pred_log_touch: torch.Tensor,
    touch: torch.Tensor,
    pred_pose: torch.Tensor,
    pose: torch.Tensor,
    *,
    pos_scale: torch.Tensor | float = 0.01,
    rot_weight: float = 10.0,
) -> dict[str, torch.Tensor]:
    """torchhand's second forward-model loss: what the thesis's touch term was after, made learnable.

    ``L = L_contact + L_log_touch + L_pos + rot_weight * L_rot`` with

    - ``contact``: binary cross-entropy of the contact logits against ``touch > 0``, mean over
      sensors and batch (every sensor gets a gradient at every step, unlike eq. 3.10's thresholds,
      which give none to a prediction between 1e-3 and 1e-1);
    - ``log_touch``: squared error of ``log`` readings, over the active sensors only (readings span
      two orders of magnitude; their mean, not their count, is what the regression should learn);
    - ``pos``: mean squared position error in units of ``pos_scale`` (metres per unit, per
      coordinate: the training data's spread), so that it is neither negligible nor dominant;
    - ``rot``: ``1 - <q, q_hat>^2`` with ``q_hat`` normalized: ``sin^2`` of half the rotation angle
      between them, smooth, zero for both ``q`` and ``-q``, and unlike ``acos`` finite in gradient
      at zero error.

    Examples:
        >>> touch = torch.tensor([[0.5, 0.0]])
        >>> pose = torch.tensor([[0.0, 0.0, 0.1, 1.0, 0.0, 0.0, 0.0]])
        >>> flipped = torch.cat([pose[:, :3], -pose[:, 3:]], dim=-1)
        >>> out = forward_model_contact_loss(torch.tensor([[9.0, -9.0]]), torch.log(touch.clamp_min(1e-9)), touch, flipped, pose)
        >>> {k: round(v.item(), 4) for k, v in out.items()}
        {'loss': 0.0001, 'contact': 0.0001, 'log_touch': 0.0, 'pos': 0.0, 'rot': 0.0}
    """
    if pred_contact.shape != touch.shape or pred_log_touch.shape != touch.shape or pred_pose.shape != pose.shape:
        raise ValueError(
            f"prediction and target shapes differ: contact {tuple(pred_contact.shape)}, log touch "
            f"{tuple(pred_log_touch.shape)} vs touch {tuple(touch.shape)}; pose {tuple(pred_pose.shape)} vs {tuple(pose.shape)}"
        )
    active = touch > 0
    contact = torch.nn.functional.binary_cross_entropy_with_logits(pred_contact, active.to(pred_contact.dtype))
    target_log = torch.log(torch.where(active, touch, torch.ones_like(touch)))
    log_touch = ((pred_log_touch - target_log).pow(2) * active).sum() / active.sum().clamp_min(1)
    pos = ((pred_pose[..., :3] - pose[..., :3]) / pos_scale).pow(2).mean()
    q_hat = torch.nn.functional.normalize(pred_pose[..., 3:], dim=-1)
    rot = (1.0 - (q_hat * pose[..., 3:]).sum(-1).pow(2)).mean()
    return {"loss": contact + log_touch + pos + rot_weight * rot, "contact": contact, "log_touch": log_touch, "pos": pos, "rot": rot}


#: A predicted reading above this counts as contact in the metrics. Below every reading the
#: sensors report in torchhand's datasets (the smallest nonzero readings are ~0.02), and ten times
#: the "off" level of eq. (3.10).
CONTACT_THRESHOLD = 1e-2


def forward_model_metrics(
    pred_touch: torch.Tensor,
    touch: torch.Tensor,
    pred_pose: torch.Tensor,
    pose: torch.Tensor,
    *,
    contact_threshold: float = CONTACT_THRESHOLD,
) -> dict[str, float]:
    """Table 4.6's test metrics plus contact precision and recall, over a whole test set [N, ...].

    - ``touch_error``: (a) the Euclidean norm of ``touch - touch_hat`` per sample, mean.
    - ``touch_error_active``: (b) the same over the active sensors only, mean over the samples with
      at least one active sensor.
    - ``angle_deg``: (c) the rotation angle between true and predicted orientation, degrees, mean
      (``q_hat`` normalized; ``q`` and ``-q`` agree).
    - ``position_mm``: (d) the Euclidean position error in millimetres, mean.
    - ``contact_precision``, ``contact_recall``: contact predicted where ``touch_hat >
      contact_threshold``, over every sensor of every sample (NaN when undefined).

    (a)-(d) come with ``<name>_std``, the spread over samples (Table 4.6 prints mean ± std).

    Examples:
        >>> pose = torch.tensor([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]])
        >>> turned = torch.tensor([[0.0, 0.003, 0.004, 0.0, 0.0, 0.0, 1.0]])  # 180 degrees, 5 mm
        >>> m = forward_model_metrics(torch.tensor([[0.0, 0.5]]), torch.tensor([[0.3, 0.5]]), turned, pose)
        >>> {k: round(v, 3) for k, v in m.items() if not k.endswith("_std")}
        {'touch_error': 0.3, 'touch_error_active': 0.3, 'angle_deg': 180.0, 'position_mm': 5.0, 'contact_precision': 1.0, 'contact_recall': 0.5}
    """
    diff = pred_touch - touch
    active = touch > 0
    any_active = active.any(-1)
    active_err = torch.linalg.vector_norm(diff * active, dim=-1)
    q_hat = torch.nn.functional.normalize(pred_pose[..., 3:], dim=-1)
    cos_half = (q_hat * pose[..., 3:]).sum(-1).abs().clamp(max=1.0)
    predicted = pred_touch > contact_threshold
    tp = (predicted & active).sum().item()
    per_sample = {
        "touch_error": torch.linalg.vector_norm(diff, dim=-1),
        "touch_error_active": active_err[any_active],
        "angle_deg": torch.rad2deg(2 * torch.acos(cos_half)),
        "position_mm": 1000 * torch.linalg.vector_norm(pred_pose[..., :3] - pose[..., :3], dim=-1),
    }
    out = {}
    for name, values in per_sample.items():
        out[name] = values.mean().item() if values.numel() else float("nan")
        out[f"{name}_std"] = values.std().item() if values.numel() > 1 else float("nan")
    out["contact_precision"] = tp / n if (n := predicted.sum().item()) else float("nan")
    out["contact_recall"] = tp / n if (n := active.sum().item()) else float("nan")
    # the order of Table 4.6, then the spreads
    order = [*per_sample, "contact_precision", "contact_recall"]
    return {k: out[k] for k in order} | {f"{k}_std": out[f"{k}_std"] for k in per_sample}
