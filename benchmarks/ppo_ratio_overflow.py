"""Why a PPO run turned NaN: the importance ratio of saturated tanh-Gaussian actions overflows.

A policy whose pre-tanh mean sits past the squashing limit samples actions at TorchRL's clamp
(1 - 1e-6); after an update moves that mean by ``shift`` (pre-tanh units), the log-probability of
the stored actions changes by tens of nats per action entry. The table gives, per shift, the largest
log-ratio over a 512-row minibatch and whether torchrl's ``ClipPPOLoss`` and torchhand's
``BoundedRatioPPOLoss`` (log-ratio bounded to +-20) return a finite loss. Writes
``benchmarks/results/ppo_ratio_overflow.json`` and ``docs/results/ppo_ratio_overflow.png``.

    python benchmarks/ppo_ratio_overflow.py
"""

from __future__ import annotations

import math
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.objectives import ClipPPOLoss

from torchhand.atomic import write_json_atomic
from torchhand.models import make_actor, make_value
from torchhand.objectives import BoundedRatioPPOLoss

ROOT = Path(__file__).resolve().parents[1]
EXP_LIMIT = math.log(torch.finfo(torch.float32).max)  # 88.72: exp overflows above it


def measure(loc: float, shift: float, n: int = 512, seed: int = 0) -> dict:
    torch.manual_seed(seed)
    actor, critic = make_actor("state", 8, Bounded(-1.0, 1.0, shape=(7,))), make_value("state", 8)
    last = actor.module[0].module[0][-1]
    kwargs = dict(clip_epsilon=0.2, entropy_coeff=0.0, critic_coeff=0.25, loss_critic_type="l2", normalize_advantage=True)
    with torch.no_grad():
        last.weight.mul_(0.01)
        last.bias[:7], last.bias[7:] = loc, -1.0
        batch = TensorDict({"state": torch.randn(n, 8)}, [n])
        actor(batch)
        batch["advantage"], batch["value_target"] = torch.randn(n, 1), torch.randn(n, 1)
        last.bias[:7] = loc - shift
        log_ratio = actor.get_dist(batch.clone()).log_prob(batch["action"]) - batch["action_log_prob"]
        plain = ClipPPOLoss(actor, critic, **kwargs)(batch.clone())["loss_objective"]
        bounded = BoundedRatioPPOLoss(actor, critic, **kwargs)(batch.clone())["loss_objective"]
    return {"loc": loc, "shift": shift, "saturated": float((batch["action"].abs() > 0.99).float().mean()),
            "max_log_ratio": float(log_ratio.abs().max()), "clip_ppo_finite": bool(torch.isfinite(plain)),
            "bounded_finite": bool(torch.isfinite(bounded))}


def main() -> None:
    rows = [measure(loc, shift) for loc in (2.0, 6.0, 12.0) for shift in (0.0, 0.1, 0.5, 1.0, 2.0)]
    print("| pre-tanh mean | shift | saturated | max abs log-ratio | ClipPPOLoss finite | bounded finite |\n|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['loc']} | {r['shift']} | {r['saturated']:.0%} | {r['max_log_ratio']:.3g} | {r['clip_ppo_finite']} | {r['bounded_finite']} |")
    write_json_atomic(ROOT / "benchmarks" / "results" / "ppo_ratio_overflow.json", {"exp_limit": EXP_LIMIT, "rows": rows})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.4))
    for loc in sorted({r["loc"] for r in rows}):
        pts = [r for r in rows if r["loc"] == loc]
        ax.plot([r["shift"] for r in pts], [max(r["max_log_ratio"], 1e-3) for r in pts], marker="o",
                label=f"pre-tanh mean {loc:g} ({pts[0]['saturated']:.0%} of entries saturated)")
    ax.axhline(EXP_LIMIT, color="#c44e52", ls="--", lw=1, label="float32 exp overflow (88.7)")
    ax.axhline(20, color="#55a868", ls=":", lw=1, label="torchhand's bound (20)")
    ax.set_yscale("log")
    ax.set_xlabel("update of the pre-tanh mean")
    ax.set_ylabel("max |log pi_new - log pi_old|")
    ax.set_title("PPO's log importance ratio over a 512-row minibatch", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out = ROOT / "docs" / "results" / "ppo_ratio_overflow.png"
    fig.savefig(out, dpi=110)
    print(f"\nwritten {out.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
