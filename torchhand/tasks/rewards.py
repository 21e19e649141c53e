"""Reward terms and task predicates as pure batched functions.

Each function works on any leading batch shape and returns unweighted values; tasks weight and sum
them (the weights' defaults are each task's ``default_weights``).
"""

from __future__ import annotations

import torch

from torchhand.geometry import canonical, quat_angle

#: The explore task's orientation grid: quaternion components rounded to multiples of 0.2.
BIN_RESOLUTION = 0.2


def dropped(object_height: torch.Tensor, rest_height: float, threshold: float) -> torch.Tensor:
    """True where the object centre is more than ``threshold`` (m) below ``rest_height``.

    Examples:
        >>> dropped(torch.tensor([0.17, 0.12]), rest_height=0.17, threshold=0.04)
        tensor([False,  True])
    """
    return object_height < rest_height - threshold


def orientation_bin(quat: torch.Tensor, resolution: float = BIN_RESOLUTION) -> torch.Tensor:
    """Index of the grid cell of an orientation (Alg. 3.1's dictionary D1).

    The quaternion's sign is made canonical (``w >= 0``, since ``q`` and ``-q`` are one
    orientation) and each component is rounded to the nearest multiple of ``resolution``
    (11 values in [-1, 1] for 0.2; ``w`` then takes 6). The cell index enumerates those values.

    Examples:
        >>> q = torch.tensor([[1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.999, 0.0, 0.0, 0.045]])
        >>> orientation_bin(q).tolist()  # q and -q share a cell; a 5 degree turn stays in it
        [13975, 13975, 13975]
        >>> orientation_bin(torch.tensor([0.97, 0.0, 0.0, 0.24])).item()  # 28 degrees: the next cell
        13976
    """
    n = round(1 / resolution)  # steps on each side of 0
    side = 2 * n + 1
    steps = torch.round(canonical(quat) / resolution).to(torch.int64) + n  # in [0, 2n]
    w, x, y, z = steps.unbind(-1)
    return ((w * side + x) * side + y) * side + z


def n_orientation_bins(resolution: float = BIN_RESOLUTION) -> int:
    """Number of cells :func:`orientation_bin` can return (an upper bound on what is reachable)."""
    side = 2 * round(1 / resolution) + 1
    return side**4


def newly_reached(
    quat: torch.Tensor, targets: torch.Tensor, claimed: torch.Tensor, tolerance: float
) -> torch.Tensor:
    """Which not-yet-claimed ``targets`` [..., K, 4] the orientation ``quat`` [..., 4] is within
    ``tolerance`` (rad, geodesic) of; returns a [..., K] bool mask.

    Examples:
        >>> q = torch.tensor([1.0, 0.0, 0.0, 0.0])
        >>> targets = torch.stack([q, -q, torch.tensor([0.0, 1.0, 0.0, 0.0])])
        >>> newly_reached(q, targets, torch.tensor([False, True, False]), tolerance=0.1)
        tensor([ True, False, False])
    """
    close = quat_angle(quat.unsqueeze(-2), targets) < tolerance
    return close & ~claimed


def palm_contact(touch: torch.Tensor, palm_index: torch.Tensor) -> torch.Tensor:
    """True where any palm sensor reads non-zero; returns shape [..., 1].

    Examples:
        >>> palm_contact(torch.tensor([[0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]), torch.tensor([0, 1]))
        tensor([[False],
                [False]])
        >>> palm_contact(torch.tensor([[0.0, 0.2, 0.0]]), torch.tensor([0, 1]))
        tensor([[True]])
    """
    return (touch[..., palm_index] != 0).any(-1, keepdim=True)


def palm_term(touch: torch.Tensor, palm_index: torch.Tensor) -> torch.Tensor:
    """Eq. (3.5)'s ``is_on_palm`` term: -1 while the palm is touched, +1 otherwise.

    Examples:
        >>> palm_term(torch.tensor([[0.5, 0.0], [0.0, 0.0]]), torch.tensor([0]))
        tensor([[-1.],
                [ 1.]])
    """
    return 1.0 - 2.0 * palm_contact(touch, palm_index).to(touch.dtype)


def height_term(object_height: torch.Tensor, height_ref: float) -> torch.Tensor:
    """Eq. (3.5)'s height term as the thesis meant it: ``h_i - h_s`` (higher is better, always <= 0
    for ``h_s`` above any reachable height). The thesis prints ``h_s - h_i``, which would reward
    lowering the object; its text says the difference is to be minimised.

    Examples:
        >>> height_term(torch.tensor([0.2, 0.25]), height_ref=0.3)
        tensor([-0.1000, -0.0500])
    """
    return object_height - height_ref
