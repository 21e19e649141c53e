"""Evaluation, in one place: in the format of thesis Table 4.4 (key metric and episode reward,
trained vs random), of a policy on an env, of a training run on a fresh env (the run's obs
normalization frozen in), and of a checkpoint into its run's ``eval.json`` (``eval_<name>.json`` for a checkpoint other
than ``last.pt``: :func:`~torchhand.checkpoint_io.eval_path`)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import torch
from omegaconf import OmegaConf
from torchrl.envs import StepCounter
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from torchhand import keys
from torchhand.atomic import locked, write_json_atomic
from torchhand.checkpoint_io import eval_path
from torchhand.errors import UserError
from torchhand.provenance import provenance
from torchhand.tasks import TASKS, TaskAttribute
from torchhand.training.envs import EnvSettings, env_settings, obs_norm_of
from torchhand.training.policy import EVAL_SEED_OFFSET, load_policy

#: task name -> what its key metric means per episode
METRIC_NAMES: Mapping[str, str] = TaskAttribute("metric_name")


def episode_metric(task: str, episode) -> float:
    """The task's key metric for one episode's rollout (``episode["next", ...]``), reduced over the
    steps as the task says (``Task.metric_reduction``)."""
    cls = TASKS[task]
    return cls.episode_metric(episode["next", cls.metric_key]).mean().item()


def _stats(values: list[float]) -> dict:
    t = torch.tensor(values, dtype=torch.float64)
    return {"mean": t.mean().item(), "std": t.std(unbiased=False).item(), "max": t.max().item(), "min": t.min().item()}


@torch.no_grad()
def evaluate_policy(env, policy, episodes: int, task: str, *, random_seed: int = 0) -> dict:
    """Run ``episodes`` episodes; ``policy=None`` acts uniformly at random (the untrained baseline).

    The random policy draws its actions from torch's generator seeded with ``random_seed`` inside
    ``torch.random.fork_rng``: its numbers depend on the env's seed and ``random_seed`` only, not on
    how much of the global generator a training run used before, and the caller's generator state
    is left as it was.

    The trained policy acts deterministically (the mode of its tanh-Gaussian). On a batched env
    (``env.batch_size == [B]``) the episodes run B at a time: each round resets every hand, steps
    them all until every counted hand's first episode has ended (a drop or the time limit, so at
    most the episode limit) and keeps each hand's first episode; a round of 32 hands costs about
    what one serial episode does, which is what makes the thesis's 1000 evaluation episodes
    affordable.
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    if policy is None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(random_seed)
            return _evaluate(env, None, episodes, task)
    return _evaluate(env, policy, episodes, task)


def _evaluate(env, policy, episodes: int, task: str) -> dict:
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        limit = _episode_limit(env)
        if env.batch_size and limit is not None:
            rollouts = _batched_episodes(env, policy, episodes, limit)
        else:
            max_steps = 100_000  # episodes end at the task's max_steps or a drop
            rollouts = (env.rollout(max_steps, policy=policy, break_when_any_done=True) for _ in range(episodes))
        metrics, rewards, lengths = [], [], []
        for episode in rollouts:
            metrics.append(episode_metric(task, episode))
            rewards.append(episode["next", keys.EPISODE_REWARD][-1].item())
            lengths.append(int(episode.shape[-1]))
    return {
        "metric": _stats(metrics),
        "episode_reward": _stats(rewards),
        "episode_length": _stats(lengths),
        "episodes": episodes,
    }


def _episode_limit(env) -> int | None:
    """The env's episode length limit (its ``StepCounter``'s ``max_steps``), if it has one."""
    for t in getattr(env, "transform", ()):
        if isinstance(t, StepCounter) and t.max_steps is not None:
            return int(t.max_steps)
    return None


def _batched_episodes(env, policy, episodes: int, limit: int):
    """Yield ``episodes`` single-episode rollouts ``[T]``, from rounds of every hand stepped together.

    A round resets every hand and steps them until each counted hand's first episode has ended
    (at most ``limit`` steps): a hand whose episode ended restarts (auto-reset) and its later steps
    are dropped, so only each hand's first episode is kept and none is cut short. Stopping at the
    last first episode rather than at ``limit`` saves up to half the steps on 1000-step episodes.
    The loop is ``env.rollout``'s (step, then the partial reset of the hands that are done), so the
    steps taken are the ones a full-length rollout takes, up to the stop.
    """
    n_hands = env.batch_size.numel()
    left = episodes
    while left > 0:
        counted = min(n_hands, left)
        td = env.reset()
        steps, ended = [], torch.zeros(n_hands, dtype=torch.bool)
        for _ in range(limit):
            td = env.rand_action(td) if policy is None else policy(td)
            td = env.step(td)
            steps.append(td)
            ended |= td["next", keys.DONE].reshape(n_hands)
            if ended[:counted].all():
                break  # before any auto-reset: the next round starts where the full-length one would
            td = env.maybe_reset(step_mdp(td, keep_other=True))
        rollout = torch.stack(steps, dim=-1).reshape(n_hands, -1)
        done = rollout["next", keys.DONE].reshape(n_hands, -1)
        for hand in range(counted):
            ends = done[hand].nonzero()
            length = int(ends[0, 0]) + 1 if len(ends) else done.shape[-1]
            yield rollout[hand, :length]
        left -= n_hands


def trained_vs_random(env, policy, episodes: int, task: str, *, random_seed: int = 0, random_env=None) -> dict:
    """The Table 4.4 pair: ``policy`` (deterministic) and a uniform random policy.

    ``random_env``: a second env made as ``env`` was (same seed), for the random policy. Played on
    ``env`` after the trained policy, the random policy's starts and goals depend on how long the
    trained policy's episodes lasted (their resets draw from the env's generator); on an env of its
    own they depend on the seed alone, its first episodes start where the trained policy's did, and
    one random evaluation stands beside any policy evaluated on that seed (``keep_best``'s best.pt).
    ``None``: both play ``env``, one after the other."""
    return {"trained": evaluate_policy(env, policy, episodes, task),
            "random": evaluate_policy(env if random_env is None else random_env, None, episodes, task,
                                      random_seed=random_seed)}


def format_table(task: str, results: dict) -> str:
    """Markdown table: rows metric / reward / max, columns trained / random."""
    cols = [c for c in ("trained", "random") if c in results]
    lines = [f"| {task} | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    lines.append(f"| key metric ({METRIC_NAMES[task]}) | " + " | ".join(_pm(results[c]["metric"]) for c in cols) + " |")
    lines.append("| max | " + " | ".join(f"{results[c]['metric']['max']:.3g}" for c in cols) + " |")
    lines.append("| episode reward | " + " | ".join(_pm(results[c]["episode_reward"]) for c in cols) + " |")
    return "\n".join(lines)


def _pm(s: dict) -> str:
    return f"{s['mean']:.3g} ± {s['std']:.3g}"


def write_eval(path: str | Path, object: str, entry: dict, **header) -> dict:
    """Merge ``entry`` as ``results[object]`` into the eval JSON at ``path`` (atomic rewrite).

    Evaluations on other objects already in the file are kept. ``provenance`` records the versions,
    torch thread count and commit (see :mod:`torchhand.provenance`): pass the training run's, else
    this process's is written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)  # outputs/zoo/<name>/ for a zoo policy, out=new/dir/eval.json
    if not all(math.isfinite(v) for v in _numbers(entry)):
        raise ValueError(f"evaluation produced non-finite numbers: {entry}")
    with locked(path):  # another process merging another object into the same file waits its turn
        data = json.loads(path.read_text()) if path.is_file() else {}
        data.update(header)
        data.setdefault("provenance", provenance())
        data.setdefault("results", {})[object] = entry
        write_json_atomic(path, data)
    return data


def _numbers(obj):
    if isinstance(obj, dict):
        for v in obj.values():
            yield from _numbers(v)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield float(obj)


def eval_env(settings, train_env, *, seed: int | None = None, object: str | None = None, episodes: int | None = None):
    """A fresh env, seeded apart from training (``seed + EVAL_SEED_OFFSET``), with the training obs
    normalization frozen in: unbatched (``episodes=None``, videos) or a batch of
    ``min(episodes, env.num_envs)`` hands.

    ``settings``: the run's :class:`~torchhand.training.EnvSettings` with ``seed`` (the run's), as
    ``train`` passes them, or a run's config (its ``seed`` unless ``seed`` is given)."""
    if not isinstance(settings, EnvSettings):  # a run's config
        seed = settings.seed if seed is None else seed
        settings = env_settings(settings)
    elif seed is None:
        raise TypeError("eval_env(EnvSettings, train_env, seed=...): the run's seed is needed (the evaluation's is "
                        "seed + EVAL_SEED_OFFSET)")
    batch = settings.eval_hands(episodes)
    env = settings.make(object=object, seed=seed + EVAL_SEED_OFFSET, batched=batch > 1, num_envs=batch)
    norm, train_norm = obs_norm_of(env), obs_norm_of(train_env)
    if norm is not None and train_norm is not None:
        norm.load_state_dict(train_norm.state_dict())
        norm.freeze()
    return env


def evaluate_run(settings, policy, train_env, *, episodes: int, object: str | None = None,
                 seed: int | None = None) -> dict:
    """Trained (deterministic) vs random policy on a fresh env with the training obs normalization.

    ``settings``: the run's :class:`~torchhand.training.EnvSettings` with ``seed``, or a run's
    config (its ``task`` and, unless ``seed`` is given, its ``seed``), as :func:`eval_env` takes them."""
    if isinstance(settings, EnvSettings):
        if seed is None:
            raise TypeError("evaluate_run(EnvSettings, ..., seed=...): the run's seed is needed")
        task = settings.task
    else:  # a run's config
        seed, task = (settings.seed if seed is None else seed), settings.task.name
    # the random policy's actions are seeded per run too (the run's evaluation seed): with one
    # action stream for every run, a sweep's random baselines differed only through the starts
    env, random_env = (eval_env(settings, train_env, seed=seed, object=object, episodes=episodes) for _ in range(2))
    return trained_vs_random(env, policy, episodes, task, random_seed=int(seed) + EVAL_SEED_OFFSET, random_env=random_env)


class EvaluationExists(UserError):
    """``eval.json`` already holds an evaluation that this one would replace (another episode count)."""


def _refuse_to_replace(path: Path, object: str, episodes: int) -> None:
    # A run's eval.json is its result (the experiment reports read it): a quick look at the policy
    # (episodes=32) must not silently replace a 1000-episode evaluation.
    try:
        held = json.loads(path.read_text())["results"][object]["trained"]["episodes"]
    except (FileNotFoundError, KeyError, TypeError, json.JSONDecodeError):
        return
    if int(held) != int(episodes):
        raise EvaluationExists(
            f"{path} already holds a {held}-episode evaluation on {object}; this one is {episodes} episodes. "
            f"Pass out=PATH to write it elsewhere, or overwrite=true to replace it")


def evaluate_checkpoint(
    checkpoint: str | Path, *, object: str | None = None, episodes: int = 100, seed: int = 0, out: str | Path | None = None,
    random: bool = True, overwrite: bool = False,
) -> dict:
    """Evaluate a checkpoint's policy (and, with ``random=True``, a random one) on ``object``
    (default: its own).

    Writes the results into ``out`` (default: :func:`eval_path`, the run directory's ``eval.json``
    for its ``last.pt``, ``eval_<name>.json`` for another checkpoint), under ``results[object]``;
    evaluations of other objects in that file are kept. An evaluation of the
    same object with another number of episodes already there (a run's 1000-episode result, say) is
    not replaced unless ``overwrite``: a :class:`EvaluationExists` says so before an episode runs.
    """
    env, policy, payload = load_policy(checkpoint, object=object, seed=seed, episodes=episodes)
    cfg = OmegaConf.create(payload["meta"]["config"])
    object = object or cfg.object.name
    path = Path(out) if out else eval_path(checkpoint)
    if not overwrite:
        _refuse_to_replace(path, object, episodes)
    # the random policy on an env of its own, made alike (trained_vs_random says why)
    random_env = load_policy(checkpoint, object=object, seed=seed, episodes=episodes)[0] if random else None
    results = trained_vs_random(env, policy, episodes, cfg.task.name, random_seed=seed, random_env=random_env) if random else {
        "trained": evaluate_policy(env, policy, episodes, cfg.task.name)}
    # env_seed: the episodes' seed (a run's own final evaluation is recipes.evaluate's seed=<run seed> + EVAL_SEED_OFFSET)
    write_eval(path, object, results, task=cfg.task.name, checkpoint=str(checkpoint), frames=payload["meta"]["frames"],
               env_seed=int(seed), trained_with=payload["meta"].get("provenance"))
    print(f"\n{cfg.task.name}: policy trained on {payload['meta']['object']} ({payload['meta']['frames']} frames), evaluated on {object}, {episodes} episodes\n")
    print(format_table(cfg.task.name, results))
    print(f"\nwritten {path}")
    return results
