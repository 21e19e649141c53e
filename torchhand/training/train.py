"""``train(cfg)``: collect with a TorchRL collector, update PPO or SAC, log, checkpoint, evaluate.

No Hydra import here: ``recipes/train.py`` composes the config and calls this; tests call it directly.
"""

from __future__ import annotations

import functools
import logging
import os
import sys
import time
import uuid
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from torchrl.collectors import Collector

from torchhand.data import TransitionWriter
from torchhand.errors import CheckpointNotFound, UserError, named
from torchhand.provenance import provenance
from torchhand.tasks import TASKS
from torchhand.training.agents import agent_kind, make_agent
from torchhand.training.algo_config import AlgoConfig, algo_config
from torchhand.training.checkpoint import (
    check_compatible,
    check_same_recipe,
    eval_path,
    is_zoo,
    load_checkpoint,
    load_replay,
    save_checkpoint,
    save_replay,
)
from torchhand.training.config import fit_budget
from torchhand.training.envs import EnvSettings, env_from_cfg, env_settings, layout, obs_norm_of, policy_keys
from torchhand.training.evaluate import eval_env, evaluate_policy, evaluate_run, format_table, write_eval
from torchhand.training.health import is_finite_state
from torchhand.training.hooks import (
    BatchStats,
    BestCheckpoint,
    DivergenceGuard,
    IntermediateEval,
    PeriodicCheckpoint,
    ProgressBar,
    ScalarLogger,
    StopOnSignal,
    TaskSchedule,
    Timings,
    TransitionRecorder,
    parse_schedule,
)
from torchhand.training.hooks.stats import batch_stats  # noqa: F401  (its old home: tests and users import it here)
from torchhand.training.interrupt import GracefulStop
from torchhand.training.logging import LoggerSettings, logger_settings, make_run_logger
from torchhand.training.loop import run_loop
from torchhand.training.policy import EVAL_SEED_OFFSET, VALIDATION_SEED_OFFSET, load_policy_into
from torchhand.training.representation import FMSettings, fm_settings, make_representation
from torchhand.training.run_settings import RunSettings, run_settings
from torchhand.training.schema import validate
from torchhand.training.widen import env_inputs, widen_payload
from torchhand.transforms import state_layout_of

#: what a run reports (printed, and logged here: Hydra's config for the commands sends this
#: logger to <run_dir>/train.log, so the log file holds the run's story and its results)
report_log = logging.getLogger("torchhand.report")


def report(text: str, *, stderr: bool = False) -> None:
    """Print ``text`` (to stderr with ``stderr=True``) and log it to ``torchhand.report``."""
    print(text, file=sys.stderr if stderr else sys.stdout, flush=True)
    for line in text.strip("\n").splitlines():
        report_log.info(line)


def _torch_threads(rs: RunSettings, settings: EnvSettings, collecting: bool) -> None:
    """While the native backend collects, its rollout pool has the cores and torch (a small MLP
    forward per step) gets one thread; the gradient updates get them all."""
    torch.set_num_threads(1 if collecting and settings.backend == "native" else rs.update_threads)


def update_threads(rs: RunSettings | DictConfig) -> int:
    """The torch thread count of the gradient updates: ``torch_threads``, else every core. It is
    what decides whether a rerun reproduces bit for bit, so provenance records it. ``rs``: the
    run's :class:`RunSettings` (:attr:`RunSettings.update_threads`) or its config."""
    if isinstance(rs, RunSettings):
        return rs.update_threads
    return int(rs.get("torch_threads") or os.cpu_count() or 1)


def _worker_env(settings: EnvSettings, seed: int):
    """Builds one collector worker's env in its own process (must be a picklable module function;
    the typed settings travel to it, not the run's config)."""
    return settings.make(seed=seed, training=True)


def make_collector(rs: RunSettings | DictConfig, env, policy, frames_left: int, frames_done: int,
                   settings: EnvSettings | None = None, algo: AlgoConfig | None = None) -> Collector:
    """A TorchRL collector over ``env`` in this process, or over ``collector.num_workers`` copies of
    it in worker processes (``collector.backend``: ``process``, or ``ray`` on a Ray cluster), built
    from ``settings``. ``rs``: the run's :class:`RunSettings`, with its ``settings`` and ``algo``
    (the batch size and SAC's warm-up), as ``train`` passes them; or a run's config, whose own
    settings are read where they are not given."""
    if not isinstance(rs, RunSettings):  # a run's config
        cfg = rs
        rs, settings, algo = run_settings(cfg), settings or env_settings(cfg), algo or algo_config(cfg.algo)
    elif settings is None or algo is None:
        raise TypeError("make_collector(RunSettings, ...) needs the run's settings (EnvSettings) and algo (AlgoConfig)")
    workers, sync = rs.collector.num_workers, rs.collector.sync
    common = dict(
        frames_per_batch=algo.frames_per_batch,
        total_frames=frames_left,
        init_random_frames=max(0, getattr(algo, "init_random_frames", 0) - frames_done),
        device=rs.device,
        auto_register_policy_transforms=False,  # the policy needs no env transform
    )
    if rs.collector.in_process:
        return Collector(env, policy, **common)
    if settings.obs_norm:
        what = f"collector.num_workers={workers}" if sync else "collector.sync=false"
        raise UserError(
            f"{what} with env.obs_norm=true: each worker process would keep its own normalization "
            f"statistics, which the checkpoint and the evaluation would not see; set env.obs_norm=false"
            + (" (or num_workers=1)" if sync else " (or collector.sync=true)")
        )
    seed = rs.seed + frames_done
    makers = [functools.partial(_worker_env, settings, seed + 1000 * i) for i in range(workers)]
    if rs.collector.backend == "ray":
        # RayCollector hands its own collectors' options through collector_kwargs (it refuses them
        # as its own keywords); Ray starts a local instance unless RAY_ADDRESS names a cluster.
        kwargs = {"auto_register_policy_transforms": common.pop("auto_register_policy_transforms")}
        return Collector(makers, policy, backend="ray", num_collectors=workers, sync=sync, collector_kwargs=kwargs, **common)
    # sync=false: TorchRL's asynchronous multi-process collector. Its workers keep stepping while
    # this process updates, so collection and the update overlap (it pays only where cores are left
    # over beside the rollout pool: on 2 cores it measured level, benchmarks/README.md) at the price
    # of stale weights: a batch is collected by the weights of one update or more before. PPO's loss
    # corrects for that through the log-probabilities stored at collection (the importance ratio),
    # as IMPALA-style learners do; how stale depends on timing, so runs do not repeat bit for bit.
    return Collector(makers, policy, backend=rs.collector.backend, num_collectors=workers, sync=sync, **common)


def _transition_writer(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, env) -> TransitionWriter:
    """``collect=true``: the run's own experience, recorded as a forward-model dataset in
    ``<run_dir>/transitions`` (the thesis collected its data while training the controller). A
    resumed run appends to it; rows recorded after the last checkpoint of a killed run stay (they
    are real transitions, only not replayed)."""
    info = {"policy": f"training ({algo.name})", "seed": rs.seed, "touch": settings.touch}
    return TransitionWriter(run.transitions, state_layout_of(env), tasks=[settings.task], info=info)


class Run:
    """A training run's directory layout."""

    def __init__(self, run_dir: str | Path):
        self.dir = Path(run_dir)
        self.checkpoints = self.dir / "checkpoints"
        self.last = self.checkpoints / "last.pt"
        self.replay = self.checkpoints / "replay.pt"  # an off-policy agent's buffer, at last.pt's frames
        # The evaluations' names are eval_path's, recipes.evaluate's defaults for these checkpoints;
        # only the names are taken, so the paths stay relative where run_dir is.
        self.eval_json = self.dir / eval_path(self.last).name
        self.best = self.checkpoints / "best.pt"  # keep_best=true: the best intermediate evaluation's policy
        self.eval_best_json = self.dir / eval_path(self.best).name
        self.transitions = self.dir / "transitions"
        # who writes this directory's checkpoints: drawn when a run starts from frame 0, carried on by
        # every resume (meta["run_id"]); best.pt of another run, an earlier one in the same
        # directory, is never taken for this one's
        self.id: str | None = None


def _payload(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, agent, env, frames: int) -> dict:
    norm = obs_norm_of(env)
    modules = {name: m.state_dict() for name, m in agent.modules().items()}
    if norm is not None:
        modules["obs_norm"] = norm.state_dict()
    return {
        "meta": {
            **layout(env, settings.task, agent.representation),
            "object": settings.object,
            "algo": algo.name,
            "synergy": settings.synergy,
            "frames": frames,
            "total_frames": rs.total_frames,
            "run_id": run.id,
            "config": rs.config_yaml,  # the resolved config: resume=true and check_same_recipe read it back
            "provenance": provenance(torch_threads=rs.update_threads),
        },
        "modules": modules,
        "optimizers": {name: o.state_dict() for name, o in agent.optimizers().items()},
        "rng": {"torch": torch.get_rng_state()},
    }


def _resolve_start(rs: RunSettings) -> tuple[Run, Path | None]:
    if rs.checkpoint:
        path = Path(rs.checkpoint)
        if not path.is_file():
            raise CheckpointNotFound(
                f"checkpoint={rs.checkpoint}: no checkpoint at {path}; pass a run's checkpoints/last.pt (or "
                f"frames_*.pt) to continue it, zoo:<name> or init_from=PATH to start a new run from a policy")
        return Run(path.resolve().parent.parent), path  # continue in the checkpoint's own run
    run = Run(rs.run_dir)
    if rs.resume:
        if not run.last.is_file():
            raise CheckpointNotFound(
                f"resume=true but there is no {run.last}; set run_dir (or hydra.run.dir) to the run to "
                f"continue, pass checkpoint=PATH, or drop resume=true to start afresh"
            )
        return run, run.last
    return run, None


def train(cfg: DictConfig, *, on_eval=None) -> dict:
    """Train the configured agent; return the final metrics (``eval/...`` and ``train/...``).

    Every ``eval_every`` frames (0: never) the deterministic policy plays ``eval_every_episodes``
    episodes on a batch of hands seeded apart from training; the mean of the task's metric is
    logged as ``eval/metric`` and passed to ``on_eval(frames, metric)`` (a tuner reports and prunes
    there: an exception it raises ends the run cleanly and propagates).

    Raises:
        ConfigError: config values of the wrong type or out of range (all of them, one per line),
            before anything is built.
        TrainingDiverged: ``max_skipped_updates`` updates in a row were non-finite; the last good
            checkpoint is kept and named in the message.
    """
    validate(cfg)
    agent_kind(cfg.algo)  # an unknown algo fails here, before fit_budget sizes batches per agent
    cfg, notes = fit_budget(cfg)
    if is_zoo(cfg.checkpoint):
        # a zoo entry is a policy alone (no critic, no optimizer, no run directory to continue in):
        # checkpoint=zoo:<name> starts a new run from it, as init_from=zoo:<name> does
        if cfg.init_from:
            raise UserError(f"checkpoint={cfg.checkpoint} and init_from={cfg.init_from}: give one start, not both")
        cfg.init_from, cfg.checkpoint = cfg.checkpoint, None
        report(f"checkpoint={cfg.init_from} starts a new run from the shipped policy (as init_from={cfg.init_from})")
    # the config typed once, here: the env, fm, logger and algo groups and the run's own keys;
    # everything below reads these, never the config
    settings, fm, log = env_settings(cfg), fm_settings(cfg), logger_settings(cfg)
    algo, rs = algo_config(cfg.algo), run_settings(cfg)
    # what reproduces the numbers: versions, the commit imported, the update thread count
    started_with = provenance(torch_threads=rs.update_threads)
    run, resume_from = _resolve_start(rs)
    torch.manual_seed(rs.seed)
    task = settings.task

    payload = None
    if resume_from:
        # the override that named the file goes in front of any error about it
        with named(*(("checkpoint", rs.checkpoint) if rs.checkpoint else ("resume", "true"))):
            payload = load_checkpoint(resume_from)
    frames = start_frames = int(payload["meta"]["frames"]) if payload else 0
    # a checkpoint from before run ids gets one now (its best.pt is then judged by its frames alone)
    run.id = (payload["meta"].get("run_id") if payload else None) or uuid.uuid4().hex
    if payload:  # before anything is built: a refused resume costs nothing and names the overrides to pass
        check_same_recipe(payload["meta"], settings, algo=algo)
    # A resumed run starts fresh episodes, seeded apart from the ones already played.
    env = env_from_cfg(settings, seed=rs.seed + frames, training=True)  # (tests patch this name)
    representation = make_representation(fm, env)  # fm.mode finetune/auxiliary/self_predictive
    agent = make_agent(algo, env, *policy_keys(fm, settings), representation=representation)
    current = layout(env, task, representation)
    if payload:
        check_compatible(payload["meta"], current)
        load_policy_into(payload, agent, env, with_optimizers=True)
        torch.set_rng_state(payload["rng"]["torch"])
        _load_replay(agent, run, frames)
    elif rs.init_from:
        with named("init_from", rs.init_from):
            start = load_checkpoint(rs.init_from)
        if rs.init_widen:  # the policy had fewer action inputs: its actor grows to this run's
            start = widen_payload(start, env_inputs(env), object=settings.object)
        check_compatible(start["meta"], current, source=f"init_from checkpoint {rs.init_from}"
                         + ("" if rs.init_widen else " (init_widen=true starts from a policy of fewer action inputs)"))
        load_policy_into(start, agent, env, with_optimizers=False)

    # total spans the learning rate's annealing; end is where this run stops
    # (stop_frames: rotate's spin stage is 1.6M frames of a 2M run, then its second stage starts there)
    total, end = rs.total_frames, rs.end
    logger = make_run_logger(log, run.dir, purge_step=frames or None)
    if frames == 0:
        logger.text("config", rs.config_yaml)
    metric_key = TASKS[task].metric_key
    stats: dict[str, float] = {}
    start_time = time.perf_counter()
    timings = Timings()
    best = None  # keep_best's hook, where the run trains
    if frames < end:
        stop = GracefulStop().__enter__()  # from here a signal ends the run after a batch, with a checkpoint
        try:
            schedule = _schedule(rs, env, frames)
            # (it steps the env once)
            collector = make_collector(rs, env, agent.policy, end - frames, frames, settings, algo)
            best = _best_checkpoint(rs, settings, algo, run, agent, env, resumed=payload, frames=frames)
            hooks = _hooks(rs, settings, algo, run, agent, env, logger, stop, timings, frames=frames, total=total,
                           last_good=str(run.last) if resume_from else None, on_eval=on_eval, schedule=schedule,
                           best=best, end=end)
        except BaseException:
            stop.__exit__()
            logger.close()
            raise
        try:
            frames = run_loop(collector, agent, hooks, frames=frames, total=total, end=end, stats=stats,
                              stop_requested=lambda: stop.requested,
                              on_phase=lambda phase: _torch_threads(rs, settings, collecting=phase == "collect"))
        finally:
            stop.__exit__()
            collector.shutdown()
    elapsed = time.perf_counter() - start_time

    results = evaluate_run(settings, agent.policy, env, episodes=rs.eval_episodes, seed=rs.seed)
    if rs.video:
        _eval_video(rs, settings, agent.policy, env, run, logger, frames)
    write_eval(run.eval_json, settings.object, results, task=task, checkpoint=str(run.last), frames=frames,
               env_seed=rs.seed + EVAL_SEED_OFFSET, provenance=started_with)
    best_results = _evaluate_best(rs, settings, run, agent, env, started_with, results, frames, best) if rs.keep_best else None
    collect_time, update_time = timings.collect_s, timings.update_s
    final = {"frames": frames, **stats, "perf/train_s": elapsed, "perf/collect_total_s": collect_time,
             "perf/update_total_s": update_time, "perf/frames_trained": frames - start_frames}
    for policy_name, res in results.items():
        final[f"eval/{policy_name}/{metric_key}_mean"] = res["metric"]["mean"]
        final[f"eval/{policy_name}/episode_reward_mean"] = res["episode_reward"]["mean"]
    if best_results is not None:
        final["best/frames"] = best_results["frames"]
        final[f"eval/best/{metric_key}_mean"] = best_results["trained"]["metric"]["mean"]
        final["eval/best/episode_reward_mean"] = best_results["trained"]["episode_reward"]["mean"]
    evaluation = {k: v for k, v in final.items() if k.startswith(("eval/trained/", "eval/random/", "eval/best/"))}
    logger.scalars(evaluation, frames)
    logger.hparams(rs.config, evaluation)  # the resolved config, flattened as the DictConfig was
    logger.close()
    _summary(settings, algo, fm, log, run, frames, elapsed, collect_time, update_time, notes, results)
    if frames < total:
        report(f"stopped at stop_frames={rs.stop_frames} of total_frames={total}; to go on to {total}:\n  "
               f"{resume_command(rs, run, without=('stop_frames',))}")
    if best_results is not None:
        report(f"\nbest intermediate evaluation's policy ({run.best}, {best_results['frames']} frames), "
               f"{rs.eval_episodes} episodes:\n\n{format_table(settings.task, best_results)}\n  evaluation: {run.eval_best_json}")
    return final


def _schedule(rs: RunSettings, env, frames: int) -> TaskSchedule | None:
    """``task.train_options.schedule`` (:attr:`RunSettings.schedule`) as a hook, its values already
    set for ``frames`` (before the collector's first reset draws a goal), or ``None`` without one."""
    ramps = parse_schedule(rs.schedule)
    if not ramps:
        return None
    if not rs.collector.in_process:
        raise UserError("task.train_options.schedule changes the task of the env in this process; collector "
                        "worker processes hold their own: set collector.num_workers=1 and collector.sync=true "
                        "(or drop the schedule)")
    return TaskSchedule(env, ramps, frames=frames)


def _hooks(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, agent, env, logger, stop, timings, *,
           frames: int, total: int, last_good, on_eval, schedule: TaskSchedule | None = None,
           end: int, best: BestCheckpoint | None = None) -> list:
    """The run's hooks, in the loop's order (torchhand.training.hooks says why this order)."""
    task = settings.task
    checkpoints = PeriodicCheckpoint(functools.partial(_checkpoint, rs, settings, algo, run, agent, env),
                                     rs.checkpoint_every, frames=frames, last_good=last_good)
    hooks = [timings, BatchStats(task)]
    if schedule is not None:
        hooks.insert(0, schedule)
    if rs.collect:
        hooks.append(TransitionRecorder(_transition_writer(rs, settings, algo, run, env), object=settings.object, task=task))
    if rs.eval_every:
        evaluated = on_eval
        if best is not None:  # best.pt first: what a tuner's on_eval raises (a prune) ends the run
            evaluated = functools.partial(_best_then, best, on_eval)
        hooks.append(IntermediateEval(functools.partial(_intermediate_eval, rs, settings, agent.policy, env), rs.eval_every,
                                      frames=frames, log_scalars=logger.scalars, on_eval=evaluated))
    hooks += [
        ScalarLogger(logger, rs.log_every),
        checkpoints,
        DivergenceGuard(agent.guard, rs.max_skipped_updates, checkpoints),
        ProgressBar(total=end, initial=frames, desc=f"{task}/{settings.object} {algo.name}",
                    metric_key=TASKS[task].metric_key, enabled=rs.progress),
        StopOnSignal(stop, checkpoints, lambda text: report(f"{text} Resume with:\n  {resume_command(rs, run)}", stderr=True)),
    ]
    return hooks


def resume_command(rs: RunSettings | None, run, *, without: tuple[str, ...] = ()) -> str:
    """The command that continues this run where it stopped: the overrides it was started with
    (Hydra's record of them in ``<run_dir>/.hydra/overrides.yaml``) less the keys in ``without``,
    ``resume=true`` and its directory. Everything comes from ``run``'s directory: ``rs`` (the run's
    settings, or ``None``) is not read."""
    record = run.dir / ".hydra" / "overrides.yaml"
    overrides = [str(o) for o in OmegaConf.load(record)] if record.is_file() else []
    dropped = ("resume=", "hydra.run.dir=", "run_dir=", "checkpoint=", *(f"{key}=" for key in without))
    kept = [o for o in overrides if not o.lstrip("+~").startswith(dropped)]
    # the command this run was started with: the installed one, or the recipe in a clone
    prog = "torchhand-train" if Path(sys.argv[0]).name == "torchhand-train" else "python -m recipes.train"
    # resume from the primary config the run was composed from: Hydra's record names it
    # (hydra.yaml); an experiment's runs record only their overrides and were composed from
    # conf/config.yaml (the thesis's settings), as were recipes.train's runs before conf/train.yaml
    hydra_record = run.dir / ".hydra" / "hydra.yaml"
    name = OmegaConf.load(hydra_record).hydra.job.get("config_name") if hydra_record.is_file() else "config"
    primary = [] if name == "train" else [f"--config-name={name or 'config'}"]
    return " ".join([prog, *primary, *kept, "resume=true", f"hydra.run.dir={run.dir}"])


def _checkpoint(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, agent, env, frames: int) -> str | None:
    """Write the periodic checkpoint and ``last.pt``; return the path, or ``None`` (and keep the
    previous ones) when a weight or a normalization statistic is not finite."""
    import warnings

    snapshot = _payload(rs, settings, algo, run, agent, env, frames)
    if not is_finite_state(snapshot["modules"]):
        warnings.warn(f"frames {frames}: non-finite weights or statistics; the checkpoint is not written and "
                      f"{run.last} keeps the last good one", stacklevel=2)
        return None
    if agent.keeps_replay:  # before last.pt: see save_replay
        save_replay(run.replay, frames, agent.replay_state())
    save_checkpoint(run.checkpoints / f"frames_{frames:09d}.pt", snapshot)
    save_checkpoint(run.last, snapshot)
    return str(run.last)


def _load_replay(agent, run, frames: int) -> None:
    """A resumed off-policy run refills its replay buffer from ``replay.pt``; where that cannot
    be done it says so and starts on an empty buffer (the run is still valid, only not the same as
    an uninterrupted one)."""
    import warnings

    if not agent.keeps_replay:  # on-policy: nothing is kept between batches
        return
    state, why_not = load_replay(run.replay, frames)
    if state is None:
        warnings.warn(f"resuming at {frames} frames with an empty replay buffer: {why_not}", stacklevel=2)
        return
    agent.load_replay_state(state)


def _best_then(best: BestCheckpoint, on_eval, frames: int, metric: float) -> None:
    best(frames, metric)
    if on_eval is not None:
        on_eval(frames, metric)


def _best_checkpoint(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, agent, env, *,
                     resumed: dict | None, frames: int) -> BestCheckpoint | None:
    """``keep_best=true``: the hook that writes ``checkpoints/best.pt``. A resumed run (``resumed``:
    the checkpoint it continues, at ``frames``) goes on from the best its ``best.pt`` records when
    that policy lies on the history being continued: written by the same run (its run id) at or
    before ``frames``. A new run in the same directory starts over, as does a run continued from an
    earlier checkpoint than best.pt's (``checkpoint=frames_N.pt``: the later history is discarded)."""
    if not rs.keep_best:
        return None
    save = functools.partial(_save_best, rs, settings, algo, run, agent, env)
    held = _held_best(run, resumed, frames) if resumed is not None and run.best.is_file() else None
    return BestCheckpoint(save, best=held["metric"] if held else None, frames=held["frames"] if held else None)


def _held_best(run, resumed: dict, frames: int) -> dict | None:
    """best.pt's record (``meta["best"]``) if it belongs to the history a resume continues, else
    ``None`` with a warning that says why it is not taken (the file stays until a new best replaces it)."""
    import warnings

    meta = load_checkpoint(run.best)["meta"]
    held, mine, theirs = meta.get("best"), resumed["meta"].get("run_id"), meta.get("run_id")
    why = None
    if held is None:
        why = "it records no best evaluation"
    elif mine is not None and theirs is not None and mine != theirs:
        why = "it was written by another run in this directory"
    elif int(held["frames"]) > frames:
        why = (f"it is from {held['frames']} frames, after the {frames} this run continues from (that later "
               f"history is not this run's)")
    if why is None:
        return held
    warnings.warn(f"keep_best=true: {run.best} is not taken as this run's best so far: {why}; the best is "
                  f"picked afresh from this run's evaluations", stacklevel=3)
    return None


def _save_best(rs: RunSettings, settings: EnvSettings, algo: AlgoConfig, run, agent, env, frames: int,
               metric: float) -> str | None:
    import warnings

    snapshot = _payload(rs, settings, algo, run, agent, env, frames)
    if not is_finite_state(snapshot["modules"]):
        warnings.warn(f"frames {frames}: the best evaluation so far ({metric:.4g}), but non-finite weights or "
                      f"statistics: {run.best} is not written", stacklevel=2)
        return None
    snapshot["meta"]["best"] = {"frames": int(frames), "metric": float(metric), "metric_key": TASKS[settings.task].metric_key,
                                "episodes": rs.eval_every_episodes,
                                "env_seed": rs.seed + VALIDATION_SEED_OFFSET + EVAL_SEED_OFFSET}
    save_checkpoint(run.best, snapshot)
    report_log.info("frames %d: best intermediate evaluation so far (%.4g), %s", frames, metric, run.best)
    return str(run.best)


def _evaluate_best(rs: RunSettings, settings: EnvSettings, run, agent, env, started_with: dict,
                   last: dict, last_frames: int, best: BestCheckpoint | None) -> dict | None:
    """The final evaluation again, of ``best.pt``'s policy: the same episodes (seed) as the last
    policy's (``last``, at ``last_frames``), into ``eval_best.json``, beside the random policy's
    from ``last`` (evaluate_run plays it on an env of its own, so it does not depend on the
    trained policy; nor is the last policy played again when it is the best). ``None`` (and a
    warning) when this run has no best: no intermediate evaluation ran, or none could be kept.

    ``best``: the run's :class:`BestCheckpoint` (``None`` when the run trained no further: then
    best.pt is judged as a resume judges it)."""
    import warnings

    if best is None:  # a finished run evaluated again (resume=true at its last frame)
        held = _held_best(run, {"meta": {"run_id": run.id}}, last_frames) if run.best.is_file() else None
        best_frames = None if held is None else int(held["frames"])
    else:
        best_frames = best.frames
    if best_frames is None:
        warnings.warn(f"keep_best=true but this run has no best policy to evaluate: no intermediate evaluation "
                      f"ran (eval_every={rs.eval_every}), or none was finite and could be written to {run.best}",
                      stacklevel=2)
        return None
    payload = load_checkpoint(run.best)
    frames = int(payload["meta"]["frames"])
    if frames != best_frames:  # (BestCheckpoint wrote or took exactly this file)
        raise RuntimeError(f"{run.best} holds {frames} frames, the run's best was at {best_frames}")
    if frames == last_frames:  # the last policy was the best: its evaluation is best.pt's
        trained = last["trained"]
    else:
        # the run is over (last.pt is written): the agent and the env's normalization become best.pt's
        load_policy_into(payload, agent, env, with_optimizers=False)
        trained = evaluate_policy(eval_env(settings, env, seed=rs.seed, episodes=rs.eval_episodes), agent.policy,
                                  rs.eval_episodes, settings.task)
    results = {"trained": trained, "random": last["random"]}
    write_eval(run.eval_best_json, settings.object, results, task=settings.task, checkpoint=str(run.best),
               frames=frames, best=payload["meta"]["best"], env_seed=rs.seed + EVAL_SEED_OFFSET, provenance=started_with)
    return {**results, "frames": frames}


def _intermediate_eval(rs: RunSettings, settings: EnvSettings, policy, train_env) -> float:
    """Mean of the task's metric over ``eval_every_episodes`` deterministic episodes (``eval/metric``),
    on validation episodes (``seed + VALIDATION_SEED_OFFSET``): what picks a policy (``keep_best``,
    a tuner) never sees the final evaluation's episodes."""
    episodes = rs.eval_every_episodes
    env = eval_env(settings, train_env, seed=rs.seed + VALIDATION_SEED_OFFSET, episodes=episodes)
    return evaluate_policy(env, policy, episodes, settings.task)["metric"]["mean"]


def _eval_video(rs: RunSettings, settings: EnvSettings, policy, train_env, run, logger, frames: int) -> None:
    """``eval.video=true``: episodes of the trained policy as MP4 + GIF in ``<run_dir>/videos`` and
    as an animated image ``eval/video`` in TensorBoard. A machine without offscreen OpenGL gets a
    warning, not a failed run: the training it finished is kept."""
    import warnings

    from torchhand.render import HandRenderer, write_video

    env = eval_env(settings, train_env, seed=rs.seed)
    try:
        renderer = HandRenderer(env, width=320, height=240)
    except (RuntimeError, ValueError) as err:
        warnings.warn(f"eval.video=true but no video: {err}", stacklevel=2)
        return
    shots = renderer.episodes(policy, rs.video_episodes)
    renderer.close()
    mp4 = write_video(shots, run.dir / "videos" / f"eval_{frames:09d}.mp4")
    gif = write_video(shots[::2], run.dir / "videos" / f"eval_{frames:09d}.gif", fps=12)
    logger.gif("eval/video", gif.read_bytes(), shots[0].shape, frames, path=gif)
    report(f"  video: {mp4}")


def _summary(settings: EnvSettings, algo: AlgoConfig, fm: FMSettings, log: LoggerSettings, run, frames, elapsed,
             collect_time, update_time, notes, results) -> None:
    fps = frames / elapsed if elapsed > 0 and collect_time > 0 else float("nan")
    report(f"\n=== {settings.task} / {settings.object} / {algo.name} / synergy={settings.synergy} / fm={'on' if fm.enabled else 'off'} ===")
    report(f"frames {frames}   time {elapsed:.0f} s   {fps:.0f} frames/s   (collect {collect_time:.0f} s, update {update_time:.0f} s)")
    if notes:
        report("fitted to the budget: " + "; ".join(notes))
    report(f"\n{format_table(settings.task, results)}\n")
    report(f"run directory: {run.dir}\n  checkpoints: {run.checkpoints}\n  evaluation: {run.eval_json}")
    where = {"tensorboard": f"tensorboard --logdir {run.dir}", "csv": f"{run.dir / 'csv'}", "wandb": f"W&B ({log.mode or os.environ.get('WANDB_MODE', 'online')}), files in {run.dir / 'wandb'}",
             "mlflow": f"MLflow, {log.tracking_uri or 'sqlite:///' + str(run.dir / 'mlflow.db')}", "none": "(logging off)"}
    report(f"  logs: {where[log.backend]}")
