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
