"""Demo: build ``make_env`` and roll a random policy, with a progress bar and a summary.

    python -m recipes.demo task=lift object=egg episodes=5 synergy=adhoc seed=0
"""

from __future__ import annotations

import time

import torch
from omegaconf import OmegaConf
from tqdm import tqdm

from torchhand import keys, make_env
from torchhand.cli import argv_entry
from torchhand.envs.constants import OBJECTS, check_choice
from torchhand.errors import UserError, named
from torchhand.synergies import SYNERGIES
from torchhand.tasks import TASKS

DEFAULTS = {"task": "lift", "object": "egg", "synergy": "adhoc", "episodes": 5, "seed": 0}


def _demo(argv: list[str]) -> dict:
    bad = [a for a in argv if "=" not in a]
    if bad:
        raise UserError(f"{bad[0]!r} is not key=value; options are {sorted(DEFAULTS)}, e.g. task=lift episodes=5")
    try:
        given = OmegaConf.from_dotlist(argv)
    except Exception as err:  # OmegaConf's parser errors have no common base class beyond Exception
        raise UserError(f"cannot read {' '.join(argv)!r} as key=value pairs ({type(err).__name__}: {str(err).splitlines()[0]})") from None
    cfg = OmegaConf.merge(OmegaConf.create(DEFAULTS), given)
    unknown = set(cfg) - set(DEFAULTS)
    if unknown:
        raise UserError(f"unknown option(s) {sorted(unknown)}; options are {sorted(DEFAULTS)} (as key=value)")
    for key, choices in (("task", TASKS), ("object", OBJECTS), ("synergy", SYNERGIES)):
        with named(key, cfg[key]):
            check_choice(key, cfg[key], choices)
    for key, low in (("episodes", 1), ("seed", 0)):
        if isinstance(cfg[key], bool) or not isinstance(cfg[key], int) or cfg[key] < low:
            raise UserError(f"{key}={cfg[key]!r}: an integer >= {low}, e.g. {key}={DEFAULTS[key]}")
    torch.manual_seed(cfg.seed)
    env = make_env(cfg.task, cfg.object, synergy=cfg.synergy, seed=cfg.seed)
    metric_key = TASKS[cfg.task].metric_key
    returns, metrics, steps = [], [], 0
    start = time.perf_counter()
    with tqdm(total=cfg.episodes, desc=f"{cfg.task}/{cfg.object} random policy", unit="ep") as bar:
        for _ in range(cfg.episodes):
            td = env.rollout(10_000)  # ends at the episode's end (max_steps) or a drop
            steps += td.shape[0]
            returns.append(td["next", keys.EPISODE_REWARD][-1].item())
            metrics.append(TASKS[cfg.task].episode_metric(td["next", metric_key]).item())
            bar.set_postfix(reward=f"{returns[-1]:.1f}", **{metric_key: f"{metrics[-1]:.2f}"})
            bar.update()
    elapsed = time.perf_counter() - start
    r, m = torch.tensor(returns), torch.tensor(metrics)
    summary = {
        "episodes": cfg.episodes,
        "steps": steps,
        "steps_per_s": steps / elapsed,
        "episode_reward_mean": r.mean().item(),
        "episode_reward_std": r.std().item() if len(r) > 1 else 0.0,
        f"{metric_key}_mean": m.mean().item(),
    }
    print(f"\n{cfg.task} / {cfg.object} / synergy={cfg.synergy} ({env.action_spec.shape[-1]}-D actions), random policy")
    for name, value in summary.items():
        print(f"  {name:<24} {value:10.3f}" if isinstance(value, float) else f"  {name:<24} {value:10d}")
    return summary


main = argv_entry("demo", _demo)

if __name__ == "__main__":
    main()
