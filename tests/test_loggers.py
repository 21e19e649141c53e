"""logger=tensorboard|csv|wandb|mlflow|none: TorchRL's loggers behind one config group, holding the
same scalar names and values for the same run (tensorboard is the reference)."""

import os
import struct
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from torchhand.training import train
from torchhand.training.logging import RunLogger

from conftest import ROOT

RUN = ["task=lift", "object=egg", "debug=smoke", "total_frames=2048", "eval_episodes=1", "torch_threads=1", "seed=3"]


def compose_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base=None):
        return compose("config", overrides=list(overrides))


# --- readers, one per backend: {name: {step: value}} ----------------------------------------------
def tensorboard_scalars(run_dir: Path) -> dict:
    """Less the step-0 copies of the final metrics that ``add_hparams`` writes for its HPARAMS tab
    (a TensorBoard-only record: no evaluation runs at frame 0)."""
    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    return {tag: {e.step: e.value for e in acc.Scalars(tag) if not (tag.startswith("eval/") and e.step == 0)}
            for tag in acc.Tags()["scalars"]}


def csv_scalars(run_dir: Path) -> dict:
    root = run_dir / "csv" / "scalars"
    out = {}
    for path in root.rglob("*.csv"):
        rows = [line.split(",") for line in path.read_text().splitlines() if line]
        out[path.relative_to(root).with_suffix("").as_posix()] = {int(s): float(v) for s, v in rows}
    return out


def _wandb_records(path: Path):
    """The records of a W&B run file (``run-<id>.wandb``): LevelDB's log format (32 KiB blocks of
    7-byte-headed chunks) after a 7-byte W&B header, each record a ``wandb_internal_pb2.Record``.
    wandb 0.30 ships no Python reader for offline runs, so the test reads them itself."""
    from wandb.proto import wandb_internal_pb2

    raw = path.read_bytes()
    assert raw[:4] == b":W&B", path
    pos, pending = 7, b""
    while pos + 7 <= len(raw):
        left = 32768 - pos % 32768
        if left < 7:  # the block's tail is padding
            pos += left
            continue
        _crc, length, kind = struct.unpack("<IHB", raw[pos:pos + 7])
        if length == 0 and kind == 0:
            pos += left
            continue
        pending += raw[pos + 7:pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # FULL or LAST chunk: a whole record
            record = wandb_internal_pb2.Record()
            record.ParseFromString(pending)
            pending = b""
            yield record


#: what W&B and TorchRL's WandbLogger add to every history row (their own step counters)
WANDB_BOOKKEEPING = ("_runtime", "_step", "_timestamp")


def wandb_scalars(run_dir: Path) -> dict:
    import json

    (run_file,) = (run_dir / "wandb").glob("offline-run-*/run-*.wandb")
    out: dict[str, dict] = {}
    for record in _wandb_records(run_file):
        if record.WhichOneof("record_type") != "history":
            continue
        row = {item.key or "/".join(item.nested_key): json.loads(item.value_json) for item in record.history.item}
        for name, value in row.items():
            if name in WANDB_BOOKKEEPING or name.endswith("/step"):
                continue
            # TorchRL's WandbLogger logs each metric beside "<its prefix>/step", the step it was given
            out.setdefault(name, {})[int(row[f"{name.rpartition('/')[0]}/step"])] = value
    return out


def wandb_run_ids(run_dir: Path) -> list[str]:
    ids = []
    for run_file in sorted((run_dir / "wandb").glob("offline-run-*/run-*.wandb")):
        ids += [r.run.run_id for r in _wandb_records(run_file) if r.WhichOneof("record_type") == "run"]
    return ids


def mlflow_scalars(run_dir: Path) -> dict:
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=f"sqlite:///{run_dir / 'mlflow.db'}")
    (run,) = [r for e in client.search_experiments() for r in client.search_runs([e.experiment_id])]
    return {name: {m.step: m.value for m in client.get_metric_history(run.info.run_id, name)} for name in run.data.metrics}


READERS = {"csv": csv_scalars, "wandb": wandb_scalars, "mlflow": mlflow_scalars}
OPTIONS = {"csv": [], "wandb": ["logger.mode=offline", "logger.tags=[smoke]"], "mlflow": []}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    saved = dict(os.environ)
    dirs = {}
    try:
        for backend in ("tensorboard", *READERS):
            run_dir = tmp_path_factory.mktemp(backend)
            train(compose_cfg(*RUN, f"logger={backend}", *OPTIONS.get(backend, []), f"run_dir={run_dir}"))
            dirs[backend] = run_dir
    finally:  # TorchRL's WandbLogger sets WANDB_MODE for the whole process
        os.environ.clear()
        os.environ.update(saved)
    return dirs


@pytest.mark.parametrize("backend", sorted(READERS))
def test_every_logger_holds_tensorboards_scalars(runs, backend):
    reference = tensorboard_scalars(runs["tensorboard"])
    assert {"train/reward", "train/entropy", "loss/objective", "reward/height", "perf/fps", "eval/trained/off_palm_mean"} <= set(reference)
    logged = READERS[backend](runs[backend])
    assert set(logged) == set(reference)
    for name in reference:
        if name.startswith("perf/"):  # timings differ from run to run
            assert logged[name].keys() == reference[name].keys(), name
            continue
        # same seed, same numbers (TensorBoard keeps float32)
        assert logged[name] == pytest.approx(reference[name], rel=1e-6, abs=1e-7), name


def test_wandb_run_is_named_tagged_and_offline(runs):
    run_dir = runs["wandb"]
    (run,) = [r.run for f in (run_dir / "wandb").glob("offline-run-*/run-*.wandb") for r in _wandb_records(f)
              if r.WhichOneof("record_type") == "run"]
    assert run.display_name == "lift-egg-ppo-seed3" and list(run.tags) == ["smoke"] and run.project == "torchhand"
    assert run.run_id == (run_dir / ".wandb_run_id").read_text().strip()


@pytest.mark.slow
def test_resumed_run_continues_its_csv_and_wandb_run(tmp_path):
    """A resumed run drops the CSV rows a killed run wrote past its checkpoint (as TensorBoard's
    purge does) and logs into the same W&B run."""
    saved = dict(os.environ)
    try:
        csv_dir, wandb_dir = tmp_path / "csv", tmp_path / "wandb"
        train(compose_cfg(*RUN, "logger=csv", f"run_dir={csv_dir}"))
        stale = csv_dir / "csv" / "scalars" / "train" / "reward.csv"
        stale.write_text(stale.read_text() + "3072,99.0\n")  # what a killed run wrote after its last checkpoint
        train(compose_cfg(*RUN, "logger=csv", f"run_dir={csv_dir}", "resume=true", "total_frames=4096"))
        steps = [int(line.split(",")[0]) for line in stale.read_text().splitlines()]
        assert steps == [1024, 2048, 3072, 4096]  # one row per step: the stale one is gone
        assert csv_scalars(csv_dir)["train/reward"][3072] != 99.0
        train(compose_cfg(*RUN, "logger=wandb", "logger.mode=offline", f"run_dir={wandb_dir}"))
        train(compose_cfg(*RUN, "logger=wandb", "logger.mode=offline", f"run_dir={wandb_dir}", "resume=true",
                          "total_frames=4096"))
        first, second = wandb_run_ids(wandb_dir)
        assert first == second
    finally:
        os.environ.clear()
        os.environ.update(saved)


def test_wandb_follows_wandb_mode_when_no_mode_is_given(tmp_path, monkeypatch):
    """Clusters set ``WANDB_MODE=offline``: with no ``logger.mode`` the run follows it (an explicit
    ``online`` in the config used to override it and fail for want of an API key)."""
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.delenv("WANDB_API_KEY", raising=False)
    saved = dict(os.environ)
    try:
        train(compose_cfg(*RUN, "logger=wandb", f"run_dir={tmp_path}"))
        assert list((tmp_path / "wandb").glob("offline-run-*/run-*.wandb"))
    finally:
        os.environ.clear()
        os.environ.update(saved)


def test_none_writes_no_logs(tmp_path):
    train(compose_cfg(*RUN, "logger=none", f"run_dir={tmp_path}"))
    assert not list(tmp_path.glob("events.out.tfevents*")) and not (tmp_path / "csv").exists()


def test_bad_logger_choices_name_the_options(tmp_path):
    with pytest.raises(ValueError, match="logger='neptune': choose one of tensorboard, csv, wandb, mlflow, none"):
        RunLogger(tmp_path, backend="neptune")
    with pytest.raises(ValueError, match="logger.mode='airplane': choose one of online, offline, disabled, or null"):
        RunLogger(tmp_path, backend="wandb", options={"mode": "airplane"})
