"""``init_widen=true``: start a run from a policy that had fewer action inputs (an action-space
curriculum: learn to spin the cube with the fingers, then add the wrist).

The new synergy set must contain every input of the old one (``adhoc`` is the first 7 of
``adhoc_wrist``). The actor's last layer is rebuilt for the new inputs: each old input keeps its
rows (mean and scale), each new one gets a zero mean (with relative control: hold the actuator
where it is) and a small exploration scale (``new_scale``, 0.05), so the widened policy acts as the
old one did while the new inputs start to learn. Why small: at the old inputs' scale (~0.4 for a
policy that spins the cube) the new wrist jitters the hand at every step and the spin it had learned
falls from 0.67 to 0.1-0.2 rad/s within 100k frames (measured on rotate). Only the actor changes: the critic must not read the
action (PPO's V(s); SAC's Q(s, a) would need new inputs too, which this does not invent).
"""

from __future__ import annotations

import torch
from omegaconf import OmegaConf
from tensordict.nn.utils import mappings

from torchhand.checkpoint_io import CheckpointMismatch
from torchhand.envs import hand_model
from torchhand.synergies import make_synergy
from torchhand.transforms import SynergyProjection


def synergy_inputs(config: dict | None, object: str) -> tuple[str, ...]:
    """The input names of the synergy set a run's ``config`` (a checkpoint's ``meta["config"]``) used."""
    cfg = OmegaConf.create(config or {})
    syn = cfg.get("synergy") or {}
    return make_synergy(syn.get("name", "adhoc"), num_synergies=syn.get("num_synergies"), hand=hand_model(object)).input_names


def env_inputs(env) -> tuple[str, ...]:
    """The input names of ``env``'s synergy projection (what its actions are)."""
    return next(t for t in env.transform if isinstance(t, SynergyProjection)).synergy.input_names


#: the scale mapping of the actor's NormalParamExtractor (torchhand.models.make_actor)
SCALE_MAPPING = "biased_softplus_1.0"


def _scale_bias(scale: float) -> float:
    """The pre-activation whose mapped scale is ``scale`` (bisection: the mapping is monotonic)."""
    f = mappings(SCALE_MAPPING)
    lo, hi = -30.0, 30.0
    for _ in range(80):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if float(f(torch.tensor(mid))) < scale else (lo, mid)
    return (lo + hi) / 2


def widen_payload(payload: dict, new_inputs: tuple[str, ...], *, object: str, new_scale: float = 0.05) -> dict:
    """``payload`` (a checkpoint) with its actor's last layer rebuilt for ``new_inputs`` (a copy;
    the rest is shared). Raises :class:`CheckpointMismatch` where the old inputs are not all among
    the new ones, or the actor has no ``2 * k`` output layer (mean and scale per input)."""
    meta = payload["meta"]
    old = synergy_inputs(meta.get("config"), object)
    missing = [n for n in old if n not in new_inputs]
    if missing:
        raise CheckpointMismatch(
            f"init_widen: the checkpoint's synergy inputs {list(old)} are not all among this run's {list(new_inputs)} "
            f"(missing {missing}); widen to a set that contains them (adhoc -> adhoc_wrist)")
    if "critic" not in payload["modules"] and "loss" in payload["modules"]:
        raise CheckpointMismatch("init_widen: the checkpoint's critic reads the action (SAC's Q networks); "
                                 "only a PPO policy (a critic of the state alone) can be widened")
    actor = dict(payload["modules"]["actor"])
    k_old, k_new = len(old), len(new_inputs)
    heads = [name for name, t in actor.items() if name.endswith("weight") and t.ndim == 2 and t.shape[0] == 2 * k_old]
    if not heads:
        raise CheckpointMismatch(f"init_widen: the checkpoint's actor has no output layer of 2 x {k_old} (mean and scale)")
    w_name = heads[-1]
    b_name = w_name.removesuffix("weight") + "bias"
    w, b = actor[w_name], actor[b_name]
    where = torch.tensor([new_inputs.index(n) for n in old])
    new_w = torch.zeros(2 * k_new, w.shape[1], dtype=w.dtype)
    new_b = torch.zeros(2 * k_new, dtype=b.dtype)
    new_w[where], new_b[where] = w[:k_old], b[:k_old]  # the means: the new inputs' stay 0
    new_b[k_new:] = _scale_bias(new_scale)  # the scales: the new inputs explore a little
    new_w[k_new + where], new_b[k_new + where] = w[k_old:], b[k_old:]
    actor[w_name], actor[b_name] = new_w, new_b
    return {**payload, "modules": {**payload["modules"], "actor": actor},
            "meta": {**meta, "action_dim": k_new, "widened_from": list(old)}}


__all__ = ["env_inputs", "synergy_inputs", "widen_payload"]
