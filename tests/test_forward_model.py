"""The forward model's modules and the thesis loss (eqs. 3.8-3.10) on hand-computed cases."""

import math

import pytest
import torch
from tensordict import TensorDict

from torchhand import keys
from torchhand.models.forward_model import encoder_of, make_forward_model
from torchhand.objectives import forward_model_loss


def pose(xyz=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0)):
    return torch.tensor([[*xyz, *quat]])


def test_position_term_is_mse():
    out = forward_model_loss(torch.zeros(1, 92), torch.zeros(1, 92), pose((0.1, 0.0, -0.2)), pose())
    assert out["pos"].item() == pytest.approx((0.01 + 0.04) / 3)
    assert out["loss"].item() == pytest.approx(out["pos"].item())


def test_rotation_term_takes_the_better_sign_per_sample():
    q = torch.tensor([0.5, 0.5, 0.5, 0.5])
    targets = torch.cat([pose(quat=q), pose(quat=q)])
    preds = torch.cat([pose(quat=-q), pose(quat=q * 0.9)])  # -q is exact; 0.9 q is 0.05 off per entry
    out = forward_model_loss(torch.zeros(2, 92), torch.zeros(2, 92), preds, targets)
    assert out["rot"].item() == pytest.approx((0.0 + 0.05) / 2)
    assert out["loss"].item() == pytest.approx(10 * out["rot"].item())


def test_sensor_term_cases():
    touch = torch.tensor([[0.8, 0.8, 0.0, 0.0, 0.3]])
    pred = torch.tensor([[0.0005, 0.5, 0.05, 0.4, 0.3]])
    # sensor 0: active, predicted off -> 5 * (0.7995)^2; sensor 1: active and predicted on -> 0;
    # sensor 2: inactive, 0.05 < 0.1 -> 0; sensor 3: inactive, predicted on -> 1 * 0.16; sensor 4: right.
    expected = math.sqrt((5 * 0.7995**2) ** 2 + 0.16**2)
    out = forward_model_loss(pred, touch, pose(), pose())
    assert out["sensors"].item() == pytest.approx(expected, rel=1e-5)
    assert forward_model_loss(pred, touch, pose(), pose(), beta=2.0)["sensors"].item() == pytest.approx(
        math.sqrt((1 * 0.7995**2) ** 2 + (0.2 * 0.16) ** 2), rel=1e-5
    )


def test_all_right_gives_zero_loss_and_finite_gradients():
    touch = torch.zeros(2, 92, requires_grad=True)
    out = forward_model_loss(touch, torch.zeros(2, 92), pose().expand(2, 7), pose().expand(2, 7))
    assert out["loss"].item() == 0.0
    out["loss"].backward()
    assert torch.isfinite(touch.grad).all()


def test_loss_has_gradients_and_rejects_bad_shapes():
    pred = torch.rand(3, 92, requires_grad=True)
    out = forward_model_loss(pred, (torch.rand(3, 92) > 0.9).float(), torch.rand(3, 7), torch.rand(3, 7))
    out["loss"].backward()
    assert torch.isfinite(pred.grad).all()
    with pytest.raises(ValueError, match="shapes differ"):
        forward_model_loss(torch.zeros(2, 92), torch.zeros(2, 91), pose(), pose())


def test_forward_model_and_its_encoder():
    fm = make_forward_model(245, 7, latent_dim=5)
    td = TensorDict({keys.STATE: torch.randn(8, 245) * 10, keys.ACTION: torch.rand(8, 7)}, batch_size=[8])
    fm(td)
    assert td[keys.LATENT].abs().max() <= 1.0  # tanh bottleneck
    enc = encoder_of(fm)
    alone = enc(TensorDict({keys.STATE: td[keys.STATE]}, batch_size=[8]))
    torch.testing.assert_close(alone[keys.LATENT], td[keys.LATENT])  # same weights
    assert keys.PRED_TOUCH not in alone.keys()
    with pytest.raises(ValueError, match="latent_dim=0"):
        make_forward_model(245, 7, latent_dim=0)


# --- torchhand's contact loss and the Table 4.6 metrics, hand-computed ---------------------------
def test_contact_loss_terms_by_hand():
    from torchhand.objectives.forward_model_loss import forward_model_contact_loss

    touch = torch.tensor([[0.5, 0.0]])
    logits = torch.zeros(1, 2)  # p = 0.5 on both sensors: BCE = log 2 each
    log_touch = torch.tensor([[math.log(0.5) + 0.3, 5.0]])  # the inactive sensor's 5.0 must not count
    half = math.radians(60) / 2  # a 60 degree turn, given unnormalized (x2): sin^2(30 deg) = 0.25
    true_pose = pose((0.1, 0.2, 0.3))
    pred_pose = pose((0.11, 0.22, 0.28), (2 * math.cos(half), 0.0, 0.0, 2 * math.sin(half)))
    out = forward_model_contact_loss(logits, log_touch, touch, pred_pose, true_pose, pos_scale=torch.tensor([0.01, 0.02, 0.01]))
    assert out["contact"].item() == pytest.approx(math.log(2), rel=1e-6)
    assert out["log_touch"].item() == pytest.approx(0.09, rel=1e-5)
    assert out["pos"].item() == pytest.approx((1 + 1 + 4) / 3, rel=1e-4)  # offsets over pos_scale, squared, mean
    assert out["rot"].item() == pytest.approx(0.25, rel=1e-5)
    assert out["loss"].item() == pytest.approx(math.log(2) + 0.09 + 2 + 10 * 0.25, rel=1e-5)
    weighted = forward_model_contact_loss(logits, log_touch, touch, pred_pose, true_pose, pos_scale=0.01, rot_weight=3.0)
    assert weighted["loss"].item() == pytest.approx(math.log(2) + 0.09 + (1 + 4 + 4) / 3 + 3 * 0.25, rel=1e-5)
    # the log-touch term averages over active sensors, across the batch
    two = forward_model_contact_loss(torch.zeros(2, 2), torch.zeros(2, 2), torch.tensor([[1.0, 0.0], [math.e, math.e]]),
                                     pose().expand(2, 7), pose().expand(2, 7))
    assert two["log_touch"].item() == pytest.approx((0 + 1 + 1) / 3, rel=1e-6)
    with pytest.raises(ValueError, match="shapes differ"):
        forward_model_contact_loss(torch.zeros(1, 3), log_touch, touch, pred_pose, true_pose)


def test_table_4_6_metrics_by_hand():
    from torchhand.objectives.forward_model_loss import forward_model_metrics

    touch = torch.tensor([[0.3, 0.0, 0.5], [0.0, 0.0, 0.0]])
    pred = torch.tensor([[0.0, 0.2, 0.5], [0.005, 0.0, 0.0]])
    c = math.cos(math.pi / 4)
    true_pose = torch.cat([pose(), pose()])
    pred_pose = torch.cat([pose((0.003, 0.004, 0.0)), pose(quat=(-c, -c, 0.0, 0.0))])  # 5 mm; a 90 degree turn, as -q
    m = forward_model_metrics(pred, touch, pred_pose, true_pose)
    err = [math.sqrt(0.3**2 + 0.2**2), 0.005]
    assert m["touch_error"] == pytest.approx(sum(err) / 2, rel=1e-5)
    assert m["touch_error_std"] == pytest.approx(abs(err[0] - err[1]) / math.sqrt(2), rel=1e-4)  # unbiased, n = 2
    assert m["touch_error_active"] == pytest.approx(0.3, rel=1e-5)  # sample 1 has no active sensor: left out
    assert math.isnan(m["touch_error_active_std"])  # one sample: no spread
    assert m["angle_deg"] == pytest.approx(45.0, rel=1e-4)
    assert m["position_mm"] == pytest.approx(2.5, rel=1e-4)
    # contact above 0.01: predicted on sensors (0,1), (0,2); active (0,0), (0,2): one hit of two each way
    assert m["contact_precision"] == pytest.approx(0.5) and m["contact_recall"] == pytest.approx(0.5)
    assert list(m)[:6] == ["touch_error", "touch_error_active", "angle_deg", "position_mm", "contact_precision", "contact_recall"]
    nothing = forward_model_metrics(torch.zeros(1, 3), torch.zeros(1, 3), pose(), pose())
    assert math.isnan(nothing["contact_precision"]) and math.isnan(nothing["contact_recall"])
    assert math.isnan(nothing["touch_error_active"])


def test_losses_and_metrics_take_any_leading_batch_shape():
    """[2, 3, ...] inputs give what the same rows flattened to [6, ...] give."""
    from torchhand.objectives.forward_model_loss import forward_model_contact_loss, forward_model_metrics

    g = torch.Generator().manual_seed(0)
    touch = (torch.rand(2, 3, 92, generator=g) > 0.7) * torch.rand(2, 3, 92, generator=g)
    pred = torch.rand(2, 3, 92, generator=g) * 0.3
    pose_t, pose_p = torch.randn(2, 3, 7, generator=g), torch.randn(2, 3, 7, generator=g)
    flat = lambda x: x.reshape(6, x.shape[-1])  # noqa: E731
    for fn, args in ((forward_model_loss, (pred, touch, pose_p, pose_t)),
                     (forward_model_contact_loss, (pred, pred.log(), touch, pose_p, pose_t))):
        a, b = fn(*args), fn(*map(flat, args))
        for k in a:
            torch.testing.assert_close(a[k], b[k], msg=k)
    m3, m2 = forward_model_metrics(pred, touch, pose_p, pose_t), forward_model_metrics(*map(flat, (pred, touch, pose_p, pose_t)))
    assert m3 == pytest.approx(m2, rel=1e-5, nan_ok=True)


def test_thesis_loss_thresholds_are_strict():
    """Eq. (3.10) at its edges: an inactive sensor predicted below 0.1 and an active one predicted at
    exactly 1e-3 are both right (no loss); below 1e-3, or at 0.1 and above, they are wrong."""
    from torchhand.objectives.forward_model_loss import ACTIVE_OFF, INACTIVE_ON

    touch = torch.tensor([[0.0, 0.5, 0.0]])
    ok = torch.tensor([[0.0005, ACTIVE_OFF, INACTIVE_ON - 1e-3]])
    assert forward_model_loss(ok, touch, pose(), pose())["sensors"].item() == 0.0
    at_on = torch.tensor([[0.0, 0.5, INACTIVE_ON]])
    assert forward_model_loss(at_on, touch, pose(), pose())["sensors"].item() == 0.0  # exactly 0.1 is not "above"
    missed = torch.tensor([[0.0, ACTIVE_OFF * 0.99, 0.0]])
    assert forward_model_loss(missed, touch, pose(), pose())["sensors"].item() == pytest.approx(5 * (0.5 - 0.99e-3) ** 2, rel=1e-4)
    with pytest.raises(ValueError, match=r"pose must be \[..., 7\] \(xyz then quaternion wxyz\); got \(1, 6\)"):
        forward_model_loss(ok, touch, pose()[:, :6], pose()[:, :6])


def test_contact_loss_defaults_and_shape_checks():
    from torchhand.objectives.forward_model_loss import forward_model_contact_loss

    touch = torch.tensor([[0.5, 0.0]])
    args = (torch.zeros(1, 2), torch.zeros(1, 2), touch, pose((0.02, 0.0, 0.0)), pose())
    assert forward_model_contact_loss(*args)["pos"].item() == pytest.approx(forward_model_contact_loss(*args, pos_scale=0.01)["pos"].item())
    assert forward_model_contact_loss(*args)["pos"].item() == pytest.approx(4 / 3, rel=1e-5)  # (0.02 / 0.01)^2 / 3
    with pytest.raises(ValueError, match="prediction and target shapes differ"):
        forward_model_contact_loss(torch.zeros(1, 2), torch.zeros(1, 3), touch, pose(), pose())  # the log-touch head alone


def test_metrics_positions_and_rounding():
    from torchhand.objectives.forward_model_loss import forward_model_metrics

    true_pose = pose((0.10, 0.20, 0.30))
    pred_pose = pose((0.103, 0.204, 0.30))
    assert forward_model_metrics(torch.zeros(1, 2), torch.zeros(1, 2), pred_pose, true_pose)["position_mm"] == pytest.approx(5.0, rel=1e-3)
    # recorded quaternions are unit only to float32 rounding: |<q, q_hat>| can exceed 1 by an ulp
    recorded = pose(quat=(1.0000001, 0.0, 0.0, 0.0))
    assert (recorded[0, 3] > 1.0).item()
    m = forward_model_metrics(torch.zeros(1, 2), torch.zeros(1, 2), pose(quat=(3.0, 0.0, 0.0, 0.0)), recorded)
    assert m["angle_deg"] == 0.0  # not NaN


def test_per_sample_terms_are_averaged_over_the_batch():
    """The sensor term is a norm per sample, then the mean over samples (not one norm over the
    batch); the contact loss normalizes each predicted quaternion on its own; contact is predicted
    strictly above the threshold."""
    from torchhand.objectives.forward_model_loss import (
        CONTACT_THRESHOLD,
        forward_model_contact_loss,
        forward_model_metrics,
    )

    touch = torch.tensor([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]])
    pred = torch.tensor([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # sample 0 misses one sensor: 5 * 0.25; sample 1 is right
    out = forward_model_loss(pred, touch, pose().expand(2, 7), pose().expand(2, 7))
    assert out["sensors"].item() == pytest.approx(5 * 0.25 / 2, rel=1e-6)
    q = torch.tensor([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    preds = torch.cat([torch.zeros(2, 3), torch.tensor([[2.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.0, 0.0]])], -1)  # each right, scaled
    c = forward_model_contact_loss(torch.zeros(2, 3), torch.zeros(2, 3), touch, preds, torch.cat([torch.zeros(2, 3), q], -1))
    assert c["rot"].item() == pytest.approx(0.0, abs=1e-6)
    at = forward_model_metrics(torch.tensor([[CONTACT_THRESHOLD, 0.0]]), torch.tensor([[0.0, 0.0]]), pose(), pose())
    assert math.isnan(at["contact_precision"])  # exactly at the threshold: no contact predicted
