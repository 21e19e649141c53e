"""Hand synergies: maps from k synergy coordinates to the 20 actuator targets.

A :class:`Synergy` is affine in action units (where [-1, 1] spans each actuator's control range):
``targets = hold * rest + matrix @ z + offset``, with ``z`` in [-1, 1]^k and ``rest`` the control the
hand held at reset. Built-in sets (thesis section 3.3):

- ``"adhoc"``: Table 3.3, 7 inputs, each moving one group of coupled joints.
- ``"adhoc_wrist"``: the same 7 and the two wrist actuators (9 inputs; not in the thesis), each a
  displacement from the wrist's rest control: the hand can level its palm (rotate learning).
- ``"human"``: ContactPose-derived Shadow Hand eigengrasps (a stand-in for the thesis's
  reference [7], whose matrices were never published), first k components (default 6).
- ``"full18"``: every finger and thumb actuator, wrist held (Experiment 6's baseline).
- ``"full20"``: every actuator.
- a user matrix: a k x 20 tensor of eigengrasp-like displacements from the rest posture.

Examples:
    >>> syn = make_synergy("adhoc")
    >>> syn.num_synergies, syn.input_names[:2]
    (7, ('robot0:A_FFJ2', 'robot0:A_MFJ2'))
    >>> make_synergy("human", num_synergies=3).matrix.shape
    torch.Size([20, 3])
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import torch

from torchhand.envs.model import HandModel, hand_model

SYNERGIES = ("adhoc", "adhoc_wrist", "human", "full18", "full20")
HUMAN_DEFAULT_K = 6
HUMAN_FILE = "contactpose_shadow_eigengrasps.json"

#: Table 3.3 in gymnasium-robotics' 0-based names: input actuator -> [(coupled actuator, alpha)],
#: meaning theta_child = alpha * theta_input in joint angle. The thesis's "Thumb 1 from Thumb 2"
#: is A_THJ0 from A_THJ1; both hinge about the same local axis and flex towards negative angles
#: (A_THJ0's range is [-90, 0] degrees), so alpha = +0.7 flexes them the same way.
ADHOC_GROUPS: dict[str, list[tuple[str, float]]] = {
    "robot0:A_FFJ2": [("robot0:A_FFJ1", 1.0)],
    "robot0:A_MFJ2": [("robot0:A_MFJ1", 1.0)],
    "robot0:A_RFJ2": [("robot0:A_RFJ1", 1.0)],
    "robot0:A_LFJ2": [("robot0:A_LFJ1", 1.0), ("robot0:A_LFJ4", 0.5)],
    "robot0:A_THJ4": [],
    "robot0:A_THJ3": [],
    "robot0:A_THJ1": [("robot0:A_THJ0", 0.7)],
}
#: Held at the rest control: the wrist, the four finger abductions and the thumb's THJ2.
ADHOC_FIXED = (
    "robot0:A_WRJ1", "robot0:A_WRJ0", "robot0:A_FFJ3", "robot0:A_MFJ3", "robot0:A_RFJ3", "robot0:A_LFJ3", "robot0:A_THJ2",
)


@dataclass(frozen=True)
class Synergy:
    """An affine map from synergy coordinates to actuator targets, in action units.

    Attributes:
        name: the set's name.
        matrix: [20, k] change of each actuator target per unit of each coordinate.
        offset: [20] constant part of the targets.
        hold: [20] bool, actuators whose target includes the rest control of the episode.
        input_names: a name per coordinate.
    """

    name: str
    matrix: torch.Tensor
    offset: torch.Tensor
    hold: torch.Tensor
    input_names: tuple[str, ...]

    @property
    def num_synergies(self) -> int:
        return self.matrix.shape[1]


def _adhoc(hand: HandModel) -> Synergy:
    """Each input spans the part of its group's range where every coupled joint can follow it:
    the input joint's range intersected with each child's range divided by alpha (for the thumb,
    A_THJ1 in [-30, 0] degrees since A_THJ0 = 0.7 * A_THJ1 cannot be positive). So targets never
    leave a control range, no clip ever binds, and the couplings hold exactly in joint angle."""
    nu = hand.nu
    names = hand.actuator_names
    matrix, offset = torch.zeros(nu, len(ADHOC_GROUPS), dtype=torch.float64), torch.zeros(nu, dtype=torch.float64)
    center, half = torch.as_tensor(hand.ctrl_center), torch.as_tensor(hand.ctrl_half_range)
    for i, (parent, children) in enumerate(ADHOC_GROUPS.items()):
        members = [(parent, 1.0), *children]
        lo = max(hand.ctrl_low[names.index(m)] / a for m, a in members)
        hi = min(hand.ctrl_high[names.index(m)] / a for m, a in members)
        c, h = (lo + hi) / 2, (hi - lo) / 2
        for m, alpha in members:
            j = names.index(m)
            matrix[j, i] = alpha * h / half[j]
            offset[j] = (alpha * c - center[j]) / half[j]
    hold = torch.tensor([n in ADHOC_FIXED for n in names])
    return Synergy("adhoc", matrix.float(), offset.float(), hold, tuple(ADHOC_GROUPS))


def _adhoc_wrist(hand: HandModel) -> Synergy:
    """Table 3.3's 7 inputs and then ``A_WRJ1``, ``A_WRJ0``, each one action unit per unit added to
    the wrist's rest control (the wrist stays held at rest, as in ``adhoc``, while its inputs are 0).
    Why: the rest wrist tilts the palm ~14 degrees, so an object turned on it turns about the palm's
    normal, not the world's z, and a goal about z drifts out of tolerance (docs/tasks.md, rotate)."""
    base = _adhoc(hand)
    wrist = torch.zeros(hand.nu, len(hand.wrist_index))
    for col, j in enumerate(hand.wrist_index):
        wrist[j, col] = 1.0
    names = tuple(hand.actuator_names[j] for j in hand.wrist_index)
    return Synergy("adhoc_wrist", torch.cat([base.matrix, wrist], dim=1), base.offset, base.hold, base.input_names + names)


def _displacements(name: str, rows: torch.Tensor, num: int | None, default: int, hand: HandModel) -> Synergy:
    """Eigengrasp-like synergies: displacements from the rest posture, scaled (only ever down) so
    that no actuator's target moves more than one action unit per unit of all coordinates
    together. That bound is what lets DeltaActionClip's per-step bound hold on the actuators."""
    rows = torch.as_tensor(rows, dtype=torch.float32)
    if rows.ndim != 2 or rows.shape[1] != hand.nu:
        raise ValueError(
            f"a synergy matrix must be k x {hand.nu} (one column per actuator in the model's order); "
            f"got shape {tuple(rows.shape)}"
        )
    total = rows.shape[0]
    k = default if num is None else num
    if not isinstance(k, int) or not 1 <= k <= total:
        raise ValueError(f"num_synergies={num!r} out of range: {name} synergies have 1 to {total} components")
    matrix = rows[:k].T.clone()
    matrix /= max(1.0, float(matrix.abs().sum(-1).max()))
    hold = torch.ones(hand.nu, dtype=torch.bool)
    return Synergy(name, matrix, torch.zeros(hand.nu), hold, tuple(f"{name}_{i}" for i in range(k)))


def human_eigengrasps() -> torch.Tensor:
    """The 20 ContactPose eigengrasps as a [20, 20] tensor (rows by explained variance) in the
    gymnasium-robotics actuator order (shipped file: see its README and MIT licence)."""
    text = resources.files("torchhand.synergies").joinpath(HUMAN_FILE).read_text()
    data = json.loads(text)
    shadow = torch.tensor([data[str(i)]["joints"] for i in range(len(data))], dtype=torch.float32)
    # Shadow order [WR_dev, WR_flex, TH5..TH1, FF4..FF2, MF4..MF2, RF4..RF2, LF5..LF2] ->
    # gymnasium-robotics order [wrist 2, FF 3, MF 3, RF 3, LF 4, TH 5].
    return torch.cat((shadow[:, :2], shadow[:, 7:], shadow[:, 2:7]), dim=1)


def make_synergy(synergies: str | torch.Tensor = "adhoc", *, num_synergies: int | None = None, hand: HandModel | None = None) -> Synergy:
    """Resolve a synergy name or a k x 20 matrix into a :class:`Synergy`.

    Raises:
        ValueError: unknown name, a matrix of the wrong width, or ``num_synergies`` out of range.
    """
    hand = hand or hand_model()
    if isinstance(synergies, str):
        if synergies not in SYNERGIES:
            raise ValueError(
                f"unknown synergy {synergies!r}; choose one of: {', '.join(map(repr, SYNERGIES))}, or pass a k x {hand.nu} matrix"
            )
        fixed_k = {"adhoc": len(ADHOC_GROUPS), "adhoc_wrist": len(ADHOC_GROUPS) + len(hand.wrist_index), "full18": hand.nu - len(hand.wrist_index), "full20": hand.nu}
        if synergies in fixed_k and num_synergies not in (None, fixed_k[synergies]):
            raise ValueError(
                f"num_synergies={num_synergies!r} out of range: {synergies!r} has exactly {fixed_k[synergies]} inputs "
                f"(only 'human' or a matrix can be cut to fewer)"
            )
        if synergies == "adhoc":
            return _adhoc(hand)
        if synergies == "adhoc_wrist":
            return _adhoc_wrist(hand)
        if synergies == "human":
            return _displacements("human", human_eigengrasps(), num_synergies, HUMAN_DEFAULT_K, hand)
        eye = torch.eye(hand.nu)
        moved = torch.ones(hand.nu, dtype=torch.bool)
        if synergies == "full18":
            moved[torch.as_tensor(hand.wrist_index)] = False
        return Synergy(synergies, eye[:, moved], torch.zeros(hand.nu), ~moved, tuple(n for n, m in zip(hand.actuator_names, moved) if m))
    return _displacements("matrix", synergies, num_synergies, len(synergies), hand)


__all__ = ["ADHOC_FIXED", "ADHOC_GROUPS", "SYNERGIES", "Synergy", "human_eigengrasps", "make_synergy"]
