"""What each config value may be: types and ranges checked before anything runs.

Hydra checks that an override names a key that exists; it does not know that ``seed`` is a
non-negative integer or that ``env.num_envs=0`` cannot train. :func:`validate` does, for every key
of the training config, and reports all mistakes at once, one line each naming the key, the value
and what is allowed. ``recipes.*`` turn the :class:`ConfigError` into that message and exit
status 2, without a Python traceback; library callers of :func:`~torchhand.training.train` get
the exception.

A rule table rather than Hydra structured configs: the groups' options differ in their keys (PPO
and SAC, each task's options), which a dataclass schema would have to spell out per option and
which Hydra already guards, while the ranges (which a schema cannot express) are what users get
wrong.

Examples:
    >>> from omegaconf import OmegaConf
    >>> validate(OmegaConf.create({"seed": 0, "env": {"num_envs": 32}}))
    >>> validate(OmegaConf.create({"seed": "abc", "env": {"num_envs": 0}}))
    Traceback (most recent call last):
      ...
    torchhand.training.schema.ConfigError: 2 config values are not allowed:
      seed='abc': an integer >= 0 (the run's random seed), e.g. seed=0
      env.num_envs=0: an integer >= 1 or null (hands stepped together), e.g. env.num_envs=32
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig, OmegaConf

from torchhand.envs.constants import OBJECTS, TOUCH_MODES
from torchhand.errors import UserError
from torchhand.synergies import SYNERGIES
from torchhand.tasks import TASKS
from torchhand.training.representation import FM_CRITICS, FM_INPUTS, FM_MODES


class ConfigError(UserError):
    """A config value of the wrong type or out of range (every such value, one per line)."""


@dataclass(frozen=True)
class Rule:
    """One key's allowed values: ``kind`` (``int``, ``float``, ``bool``, ``choice``, ``ints``),
    bounds, whether null is allowed, and an example value for the message."""

    kind: str
    what: str
    example: Any
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    nullable: bool = False
    choices: tuple = ()

    def allowed(self) -> str:
        if self.kind == "bool":
            text = "true or false"
        elif self.kind == "choice":
            text = "one of " + ", ".join(map(str, self.choices))
        else:
            bounds = []
            if self.low is not None:
                bounds.append(f"{'>' if self.low_open else '>='} {self.low:g}")
            if self.high is not None:
                bounds.append(f"{'<' if self.high_open else '<='} {self.high:g}")
            if self.kind == "ints":
                text = "a list of integers" + (f", each {' and '.join(bounds)}" if bounds else "") + ", at least one"
            else:
                text = f"{'an integer' if self.kind == 'int' else 'a number'} {' and '.join(bounds)}".strip()
        return f"{text}{' or null' if self.nullable else ''} ({self.what})"

    def check(self, value) -> bool:
        if value is None:
            return self.nullable
        if self.kind == "bool":
            return isinstance(value, bool)
        if self.kind == "choice":
            return value in self.choices
        if self.kind == "ints":
            return isinstance(value, (list, tuple)) and len(value) > 0 and all(self._number(v, integer=True) for v in value)
        return self._number(value, integer=self.kind == "int")

    def _number(self, value, *, integer: bool) -> bool:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return False
        if integer and not isinstance(value, int):
            return False
        if not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)


def _int(what, example, low=None, **kw):
    return Rule("int", what, example, low=low, **kw)


def _num(what, example, low=None, high=None, **kw):
    return Rule("float", what, example, low=low, high=high, **kw)


def _bool(what):
    return Rule("bool", what, "true")


def _choice(what, choices):
    return Rule("choice", what, choices[0], choices=tuple(choices))


_TORCH_THREADS = _int("threads for torch; null for every core (the default: $TORCHHAND_TORCH_THREADS, else null)", 1, 1,
                      nullable=True)

#: every checked key of the training config; keys a config does not have are skipped
RULES: dict[str, Rule] = {
    "seed": _int("the run's random seed", 0, 0),
    "total_frames": _int("frames to train", 700000, 1),
    "stop_frames": _int("frames at which the run stops early, its learning rate annealed over total_frames; null: total_frames",
                        1600000, 1, nullable=True),
    "eval_episodes": _int("episodes of the final evaluation", 20, 1),
    "eval_every": _int("frames between intermediate evaluations, 0 for none", 0, 0),
    "eval_every_episodes": _int("episodes per intermediate evaluation", 32, 1),
    "keep_best": _bool("keep the best intermediate evaluation's policy as checkpoints/best.pt (needs eval_every)"),
    "max_skipped_updates": _int("non-finite updates in a row before the run stops, 0 for never", 50, 0),
    "checkpoint_every": _int("frames between checkpoints", 50000, 1),
    "log_every": _int("collector batches between log writes", 1, 1),
    "torch_threads": _int("threads for the updates; null for every core (the default: $TORCHHAND_TORCH_THREADS, else null)", 1, 1, nullable=True),
    "resume": _bool("continue <run_dir>/checkpoints/last.pt"),
    "init_widen": _bool("start from a policy of fewer action inputs"),
    "progress": _bool("show a progress bar"),
    "collect": _bool("record the run's transitions"),
    "eval.video": _bool("render the trained policy"),
    "eval.video_episodes": _int("episodes in the video", 1, 1),
    "collector.num_workers": _int("collector processes", 1, 1),
    "collector.backend": _choice("where experience is collected", ["process", "ray"]),
    "collector.sync": _bool("wait for each batch (true) or keep collecting during updates (false)"),
    "env.num_envs": _int("hands stepped together", 32, 1, nullable=True),
    "env.num_threads": _int("rollout threads; null for one per core", 2, 1, nullable=True),
    "env.max_delta": _num("largest target change per step, a fraction of each half range", 0.1, 0, 2, low_open=True),
    "env.control": _choice("relative or absolute targets", ["delta", "absolute"]),
    "env.touch": _choice("touch sensor mode", ["continuous", "boolean", "log"]),
    "env.backend": _choice("physics backend", ["native", "gym", "warp"]),
    "env.obs_norm": _bool("running mean/std of the state"),
    "env.obs_norm_decay": _num("the state normalization's decay per step (1.0: no forgetting)", 0.9999, 0, 1, low_open=True),
    "algo.hidden_sizes": Rule("ints", "units per hidden layer", "[256,256]", low=1),
    "algo.frames_per_batch": _int("frames per collector batch", 4096, 1),
    "algo.minibatch_size": _int("frames per PPO minibatch", 512, 1),
    "algo.epochs": _int("PPO epochs per batch", 10, 1),
    "algo.max_grad_norm": _num("gradient clipping norm; null for none", 0.5, 0, low_open=True, nullable=True),
    "algo.anneal_lr": _bool("decay the learning rate linearly to 0"),
    "algo.compile": _bool("torch.compile the loss step"),
    "algo.gae.gamma": _num("discount", 0.99, 0, 1),
    "algo.gae.lmbda": _num("GAE lambda", 0.95, 0, 1),
    "algo.loss.clip_epsilon": _num("PPO clip range", 0.2, 0, low_open=True),
    "algo.loss.entropy_coeff": _num("entropy bonus weight", 0.0, 0),
    "algo.loss.critic_coeff": _num("critic loss weight", 0.25, 0),
    "algo.optimizer.lr": _num("learning rate; 0 freezes the weights", 3.0e-4, 0),
    "algo.gamma": _num("discount", 0.99, 0, 1),
    "algo.batch_size": _int("SAC batch size", 256, 1),
    "algo.buffer_size": _int("replay buffer size (frames)", 10000, 1),
    "algo.init_random_frames": _int("random-action frames before SAC updates", 25600, 0),
    "algo.utd_ratio": _num("gradient updates per collected frame", 1.0, 0, low_open=True),
    "algo.target_update.eps": _num("target network decay", 0.995, 0, 1),
    "algo.her": Rule("choice", "hindsight relabelling of the goal; null for none", "future", nullable=True,
                     choices=("future", "final", "episode")),
    "algo.her_ratio": _num("share of each minibatch relabelled", 0.8, 0, 1, low_open=True),
    "algo.critic.out_features": _int("outputs per Q network (TQC: quantiles)", 25, 1),
    "algo.critic.batch_renorm.momentum": _num("batch renormalization's running-statistics rate", 0.01, 0, 1, low_open=True),
    "algo.critic.batch_renorm.warmup_steps": _int("updates before batch renormalization uses its running statistics", 100000, 0),
    "algo.loss.num_qvalue_nets": _int("Q networks in the ensemble", 2, 1),
    "algo.loss.top_quantiles_to_drop_per_net": _int("TQC: top quantiles dropped per Q network in the target", 2, 0),
    "env.joint_history": _int("steps of joint angles in the state", 3, 1),
    "env.prev_action": _bool("the last step's targets in the state"),
    "env.touch_threshold": _num("the reading a boolean touch sensor must exceed", 0.01, 0),
    "synergy.num_synergies": _int("synergy inputs", 6, 1, nullable=True),
    "task.options.max_steps": _int("steps per episode", 100, 1),
    "fm.enabled": _bool("feed the policy the forward model's latent"),
    "fm.critic": Rule("choice", "the critic's input; null: the mode's own", "state", nullable=True, choices=FM_CRITICS),
    "fm.mode": _choice("how the encoder is trained", FM_MODES),
    "fm.inputs": _choice("what the policy reads", FM_INPUTS),
    "fm.aux_coeff": _num("the representation loss's weight", 1.0, 0),
    "fm.target_tau": _num("the target encoder's update rate", 0.01, 0, 1, low_open=True),
    "fm.encoder_lr": _num("the trainable encoder's learning rate; null: the agent's", 1.0e-4, 0, low_open=True, nullable=True),
    "fm.encoder_warmup": _int("frames over which the encoder's learning rate rises from 0", 100000, 0),
}


#: ``recipes.evaluate``'s config (conf/evaluate/evaluate.yaml)
_OBJECT = Rule("choice", "the object; null: the checkpoint's own", "egg", nullable=True, choices=tuple(OBJECTS))

EVALUATE_RULES: dict[str, Rule] = {
    "object": _OBJECT,
    "seed": _int("the evaluation's random seed", 0, 0),
    "episodes": _int("episodes per policy", 100, 1),
    "overwrite": _bool("replace an evaluation of another episode count"),
    "torch_threads": _TORCH_THREADS,
}

#: ``recipes.render``'s config (conf/render/render.yaml)
RENDER_RULES: dict[str, Rule] = {
    "object": _OBJECT,
    "task": _choice("the random policy's task", tuple(sorted(TASKS))),
    "seed": _int("the episodes' random seed", 0, 0),
    "episodes": _int("episodes per policy", 3, 1),
    "max_steps": _int("steps per episode, at most", 1000, 1),
    "width": _int("frame width in pixels (at most the model's offscreen buffer, 640)", 480, 1, high=640),
    "height": _int("frame height in pixels (at most the model's offscreen buffer, 480)", 360, 1, high=480),
    "fps": _int("frames per second of the video", 25, 1),
    "gif_stride": _int("every n-th frame in the GIF", 2, 1),
    "mp4": _bool("write an MP4"),
    "gif": _bool("write a GIF"),
    "torch_threads": _TORCH_THREADS,
}

#: ``recipes.collect``'s config (conf/collection/collect.yaml); ``objects`` and ``policy`` are
#: checked where they are used (a list of names, a checkpoint path), each message naming its key
COLLECT_RULES: dict[str, Rule] = {
    "task": _choice("the task whose episodes the random policy plays", tuple(sorted(TASKS))),
    "frames": _int("transitions per object", 100000, 1),
    "synergy": _choice("the random policy's action space", SYNERGIES),
    "touch": _choice("touch readings", tuple(TOUCH_MODES)),
    "num_envs": _int("hands stepped together", 32, 1),
    "frames_per_batch": _int("frames per collector batch", 4096, 1),
    "chunk_size": _int("rows per memory-mapped chunk", 65536, 1),
    "seed": _int("the collection's random seed", 0, 0),
    "progress": _bool("show a progress bar"),
}

#: ``recipes.train_fm``'s config (conf/train_fm/train_fm.yaml)
TRAIN_FM_RULES: dict[str, Rule] = {
    "latent_dim": _int("the latent code's size (thesis: 5, 10, 20, 40)", 40, 1),
    "batch_size": _int("rows per gradient step (thesis: 128, 256)", 256, 1),
    "loss": _choice("the forward model's loss", ("thesis", "contact")),
    "beta": _num("the pose term's weight", 10.0, 0),
    "lr": _num("Adam's learning rate", 1.0e-3, 0, low_open=True),
    "max_epochs": _int("epochs at most", 300, 1),
    "patience": _int("epochs without a better validation loss before stopping", 15, 1),
    "test_fraction": _num("share of the rows held out for the test set", 0.2, 0, 1, low_open=True, high_open=True),
    "val_fraction": _num("share of the rest held out for validation", 0.3, 0, 1, low_open=True, high_open=True),
    "max_transitions": _int("rows drawn at random to train on; null for all", 100000, 1, nullable=True),
    "encoder_hidden": Rule("ints", "the encoder's hidden widths", "[256,128]", low=1),
    "decoder_hidden": Rule("ints", "the decoder's hidden widths", "[128,256]", low=1),
    "seed": _int("the split's and the weights' random seed", 0, 0),
    "progress": _bool("show a progress bar"),
    "tensorboard": _bool("log the losses to TensorBoard"),
    "torch_threads": _TORCH_THREADS,
}

_MISSING = object()


def problems(cfg: DictConfig, rules: dict[str, Rule] | None = None) -> list[str]:
    """One line per value of ``cfg`` that ``rules`` (default :data:`RULES`) does not allow."""
    out = []
    for key, rule in (rules or RULES).items():
        value = _select(cfg, key)
        if value is _MISSING or rule.check(value):
            continue
        out.append(problem(key, value, rule))
    return out


def problem(key: str, value, rule: Rule) -> str:
    """The line that refuses ``key=value``: the value, what ``rule`` allows and an example."""
    return f"{key}={value!r}: {rule.allowed()}, e.g. {key}={rule.example}"


def refuse(found: list[str]) -> None:
    """Raise :class:`ConfigError` listing ``found`` (lines of :func:`problem`), if any."""
    if found:
        head = "1 config value is not allowed" if len(found) == 1 else f"{len(found)} config values are not allowed"
        raise ConfigError(f"{head}:\n  " + "\n  ".join(found))


def _select(cfg: DictConfig, key: str):
    """The resolved value at ``key``, or ``_MISSING`` where the config has no such key."""
    if OmegaConf.select(cfg, key, default=_MISSING, throw_on_missing=False) is _MISSING:
        return _MISSING
    value = OmegaConf.select(cfg, key, throw_on_resolution_failure=False)
    if isinstance(value, DictConfig):
        return _MISSING
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_list(value) else value


def validate(cfg: DictConfig, rules: dict[str, Rule] | None = None) -> None:
    """Raise :class:`ConfigError` listing every value of ``cfg`` that ``rules`` (default
    :data:`RULES`, the training config's) does not allow."""
    refuse(problems(cfg, rules))


__all__ = ["COLLECT_RULES", "ConfigError", "EVALUATE_RULES", "RENDER_RULES", "RULES", "TRAIN_FM_RULES", "Rule", "problem", "problems", "refuse", "validate"]
