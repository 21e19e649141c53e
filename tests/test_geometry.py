"""Quaternion helpers against MuJoCo's own implementations (mju_mulQuat, mju_axisAngle2Quat,
mju_euler2Quat, mju_subQuat) on random inputs: an independent reference, in float64."""

import math

import mujoco
import numpy as np
import pytest
import torch

from torchhand.geometry import canonical, euler_xyz_to_quat, quat_angle, quat_from_axis_angle, quat_mul, quat_mul_np
from torchhand.tasks import rewards

RNG = np.random.default_rng(0)
N = 200


def random_quats(n=N, scale=1.0):
    q = RNG.normal(size=(n, 4))
    return scale * q / np.linalg.norm(q, axis=-1, keepdims=True)


def mj(fn, *args, out=4):
    res = np.zeros(out)
    fn(res, *args)
    return res


def test_quat_mul_is_the_hamilton_product():
    a, b = random_quats(), random_quats()
    expected = np.stack([mj(mujoco.mju_mulQuat, x, y) for x, y in zip(a, b)])
    got = quat_mul(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(quat_mul_np(a, b), expected, atol=1e-12)
    # batch dimensions broadcast like the tasks use them: [..., K, 4] against [..., 1, 4]
    many = quat_mul(torch.from_numpy(a[:5, None]).expand(5, 3, 4), torch.from_numpy(b[:3][None]).expand(5, 3, 4))
    np.testing.assert_allclose(many[2, 1].numpy(), mj(mujoco.mju_mulQuat, a[2], b[1]), atol=1e-12)


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_axis_angle(axis):
    angles = RNG.uniform(-2 * np.pi, 2 * np.pi, size=N)
    vec = np.eye(3)["xyz".index(axis)]
    expected = np.stack([mj(mujoco.mju_axisAngle2Quat, vec, a) for a in angles])
    got = quat_from_axis_angle(axis, torch.from_numpy(angles))
    assert got.dtype == torch.float32  # the tasks' dtype, whatever the angle's
    np.testing.assert_allclose(got.double().numpy(), expected, atol=1e-6)
    custom = torch.tensor([0.0, 0.6, 0.8])
    np.testing.assert_allclose(quat_from_axis_angle(custom, torch.tensor(1.1)).double().numpy(),
                               mj(mujoco.mju_axisAngle2Quat, custom.double().numpy(), 1.1), atol=1e-6)


def test_geodesic_angle():
    a, b = random_quats(), random_quats()
    expected = []
    for x, y in zip(a, b):
        rel = mj(mujoco.mju_subQuat, x, y, out=3)  # the rotation vector from y to x: its norm is the angle
        expected.append(np.linalg.norm(rel))
    got = quat_angle(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    np.testing.assert_allclose(got, np.asarray(expected), atol=1e-6)
    assert (got >= 0).all() and (got <= np.pi + 1e-9).all()
    q = torch.from_numpy(a)
    np.testing.assert_allclose(quat_angle(q, -q).numpy(), 0.0, atol=1e-6)
    # rounding can push |<a, b>| a hair above 1: the angle stays 0, not NaN
    assert quat_angle(torch.tensor([1.0, 0.0, 0.0, 0.0]), torch.tensor([1.0 + 1e-7, 0.0, 0.0, 0.0])).item() == 0.0


def test_canonical_is_unit_with_w_at_least_zero():
    q = torch.from_numpy(random_quats(scale=3.0))
    c = canonical(q)
    np.testing.assert_allclose(c.norm(dim=-1).numpy(), 1.0, atol=1e-12)
    assert (c[:, 0] >= 0).all()
    # the same orientation: c is +-q / |q|
    unit = q / q.norm(dim=-1, keepdim=True)
    assert torch.minimum((c - unit).abs().amax(-1), (c + unit).abs().amax(-1)).max() < 1e-12


def test_euler_xyz_is_extrinsic_xyz():
    euler = RNG.uniform(-np.pi, np.pi, size=(N, 3))
    expected = np.stack([mj(mujoco.mju_euler2Quat, e, "XYZ") for e in euler])  # upper case: fixed axes
    got = euler_xyz_to_quat(euler)
    assert got.shape == (N, 4) and got.dtype == np.float64
    np.testing.assert_allclose(got, expected, atol=1e-12)
    np.testing.assert_allclose(euler_xyz_to_quat(euler[0]), expected[0], atol=1e-12)  # one triple


# --- the reward predicates at their boundaries ------------------------------------------------
def test_predicates_are_strict_at_the_boundary():
    # exactly representable numbers: 0.25 below 0.5 is exactly at the threshold, not dropped
    assert rewards.dropped(torch.tensor([0.25, 0.2499]), rest_height=0.5, threshold=0.25).tolist() == [False, True]
    q = torch.tensor([1.0, 0.0, 0.0, 0.0])
    target = quat_from_axis_angle("z", torch.tensor(0.5))
    at = quat_angle(q, target).item()
    assert not rewards.newly_reached(q, target[None], torch.tensor([False]), tolerance=at).item()
    assert rewards.newly_reached(q, target[None], torch.tensor([False]), tolerance=at + 1e-6).item()


def test_palm_term_keeps_the_touch_dtype():
    touch = torch.zeros(2, 3, dtype=torch.float64)
    touch[0, 1] = 0.5
    out = rewards.palm_term(touch, torch.tensor([1]))
    assert out.dtype == torch.float64 and out.flatten().tolist() == [-1.0, 1.0]


def test_orientation_bins_are_one_per_grid_cell():
    """Every grid cell (canonical quaternion rounded to multiples of 0.2) gets its own index in
    [0, 11^4), and the index depends only on the cell: checked on 20,000 random orientations
    against the rounded components computed here."""
    q = torch.from_numpy(random_quats(20_000))
    idx = rewards.orientation_bin(q)
    assert idx.min() >= 0 and idx.max() < rewards.n_orientation_bins()
    c = q / q.norm(dim=-1, keepdim=True)
    c = torch.where(c[:, :1] < 0, -c, c)
    cells = torch.round(c / 0.2).to(torch.int64)
    cell_of = {}
    for cell, i in zip(map(tuple, cells.tolist()), idx.tolist()):
        assert cell_of.setdefault(i, cell) == cell  # no index is shared by two cells
    assert len(set(map(tuple, cells.tolist()))) == len(cell_of)  # and no cell has two indices
    assert len(cell_of) > 1000 and math.isfinite(float(idx.float().mean()))


def test_quat_to_matrix_matches_mujoco():
    """Against MuJoCo's own mju_quat2Mat (an independent implementation), on random unit quaternions
    of both signs."""
    import mujoco
    import numpy as np

    from torchhand.geometry import quat_to_matrix

    q = torch.nn.functional.normalize(torch.randn(50, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(0)), dim=-1)
    ours = quat_to_matrix(q)
    for i in range(50):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q[i].numpy())
        assert np.allclose(ours[i].numpy().reshape(-1), mat, atol=1e-12)
    assert torch.allclose(quat_to_matrix(-q), ours)


def test_canonical_normalizes_any_length_and_picks_the_sign():
    """Not only unit inputs: a quaternion of length 0.5 or 3 comes back unit, with w >= 0."""
    from torchhand.geometry import canonical

    q = torch.tensor([[0.5, 0.5, 0.5, 0.5], [-0.5, 0.5, 0.5, 0.5], [0.2, 0.2, -0.2, 0.2]], dtype=torch.float64)
    scaled = q * torch.tensor([[0.5], [3.0], [1.0]], dtype=torch.float64)
    out = canonical(scaled)
    torch.testing.assert_close(out.norm(dim=-1), torch.ones(3, dtype=torch.float64), rtol=0, atol=1e-12)
    torch.testing.assert_close(out[1], -q[1] / q[1].norm())
    assert (out[:, 0] >= 0).all()
