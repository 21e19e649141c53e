"""The batch's scalars: ``train/*`` (episode reward, length, the task's metric), ``reward/<term>``,
the agent's health scalars, action saturation and the physics restarts."""

from __future__ import annotations

from torchhand import keys
from torchhand.tasks import TASKS
from torchhand.training.health import action_saturation
from torchhand.training.hooks.base import Hook, Step


def batch_stats(batch, task: str) -> dict[str, float]:
    """Scalars of one collector batch: ``train/*`` and ``reward/<term>``."""
    nxt = batch["next"]
    stats = {"train/reward": nxt[keys.REWARD].mean().item()}
    done = nxt[keys.DONE].squeeze(-1)
    metric_key = TASKS[task].metric_key
    if done.any():
        stats["train/episode_reward"] = nxt[keys.EPISODE_REWARD][done].mean().item()
        stats["train/episode_length"] = nxt[keys.STEP_COUNT][done].float().mean().item()
    if TASKS[task].metric_reduction == "mean":  # a share of steps: every step of the batch counts
        stats[f"train/{metric_key}"] = nxt[metric_key].float().mean().item()
    elif done.any():
        stats[f"train/{metric_key}"] = nxt[metric_key][done].float().mean().item()
    for term in nxt[keys.REWARD_TERMS].keys():  # the task's terms and any RewardTerm of the user's
        stats[f"reward/{term}"] = nxt[keys.reward_term(term)].mean().item()
    return stats


class BatchStats(Hook):
    """Writes the batch's scalars into ``step.stats``; the agent's ``health/*`` losses move there
    as ``train/*`` (training/health.py: what to look at when a run goes wrong)."""

    def __init__(self, task: str):
        self.task = task
        self.sim_resets = 0

    def after_update(self, step: Step) -> None:
        step.stats.update(batch_stats(step.batch, self.task))
        health = [k for k in step.losses if k.startswith("health/")]
        step.stats.update({f"train/{k.removeprefix('health/')}": step.losses.pop(k) for k in health})
        step.stats["train/action_saturation"] = action_saturation(step.batch)
        self.sim_resets += int(step.batch["next", keys.SIM_RESET].sum())
        step.stats["perf/sim_resets"] = self.sim_resets  # hands restarted after an unstable step, this run


class Timings(Hook):
    """The run's wall-clock totals of collecting and updating (the summary's split)."""

    def __init__(self):
        self.collect_s = self.update_s = 0.0

    def after_update(self, step: Step) -> None:
        self.collect_s += step.collect_s
        self.update_s += step.update_s
