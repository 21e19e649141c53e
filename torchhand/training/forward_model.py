"""``train_forward_model(cfg)``: the thesis's forward-model training (section 4.4) and Table 4.6's metrics.

Shuffle, hold out ``test_fraction`` (20 %) for test and ``val_fraction`` (30 %) of the rest for
validation; Adam (lr 1e-3, betas 0.9/0.999) on minibatches of ``batch_size``; early stopping on the
validation loss with ``patience`` 15 epochs; the best epoch's weights are kept. TensorBoard gets the
training and validation loss per epoch (Figure 4.4); ``metrics.json`` beside the checkpoint gets the
test metrics.

No Hydra import here: ``recipes/train_fm.py`` composes the config and calls this.
"""

from __future__ import annotations

import copy
import json
import math
import os
import time
from pathlib import Path

import torch
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDict
from tqdm import tqdm

from torchhand import keys
from torchhand.atomic import write_json_atomic, write_text_atomic
from torchhand.data import load_transitions
from torchhand.errors import UserError, named
from torchhand.models.forward_model import load_forward_model, make_forward_model, save_forward_model, set_normalization
from torchhand.objectives import ForwardModelLoss, forward_model_metrics
from torchhand.training.logging import RunLogger
from torchhand.training.summarize import markdown_table

STATE_SCALE_FLOOR = 1e-2  # as the controller's obs norm: rarely active sensors must not blow up
POS_SCALE_FLOOR = 1e-3
EVAL_CHUNK = 16_384
METRIC_NAMES = ("touch_error", "touch_error_active", "angle_deg", "position_mm", "contact_precision", "contact_recall")


def split_indices(n: int, *, test_fraction: float, val_fraction: float, seed: int) -> dict[str, torch.Tensor]:
    """A seeded shuffle of ``range(n)`` cut into test, validation and training indices.

    Examples:
        >>> s = split_indices(100, test_fraction=0.2, val_fraction=0.3, seed=0)
        >>> {k: len(v) for k, v in s.items()}
        {'test': 20, 'val': 24, 'train': 56}
    """
    for name, f in (("test_fraction", test_fraction), ("val_fraction", val_fraction)):
        if not 0 < f < 1:
            raise UserError(f"{name}={f} must be in (0, 1) (thesis: test 0.2, validation 0.3 of the rest)")
    perm = torch.randperm(n, generator=torch.Generator().manual_seed(int(seed)))
    n_test = int(round(test_fraction * n))
    n_val = int(round(val_fraction * (n - n_test)))
    if n - n_test - n_val < 2 or n_val < 1 or n_test < 1:  # the normalization's spread needs two training rows
        raise UserError(f"{n} transitions are too few to split into test, validation and training sets "
                        f"(at least 2 training rows); collect more or raise max_transitions")
    return {"test": perm[:n_test], "val": perm[n_test : n_test + n_val], "train": perm[n_test + n_val :]}


def subset(rows: TensorDict, max_transitions: int | None, seed: int) -> TensorDict:
    """``max_transitions`` rows drawn at random (seeded), in dataset order; all rows for ``None``.

    A random subset, not the first rows: those would all be the first object's.
    """
    if not max_transitions or max_transitions >= rows.shape[0]:
        return rows
    keep = torch.randperm(rows.shape[0], generator=torch.Generator().manual_seed(int(seed) + 1))[: int(max_transitions)]
    return rows[keep.sort().values]


def _evaluate(loss_module: ForwardModelLoss, data: TensorDict) -> dict[str, float]:
    """Mean loss terms over ``data`` (chunk means weighted by chunk size)."""
    sums: dict[str, float] = {}
    with torch.no_grad():
        for start in range(0, data.shape[0], EVAL_CHUNK):
            part = data[start : start + EVAL_CHUNK]
            out = loss_module(part)
            w = part.shape[0] / data.shape[0]
            total = sum(v for k, v in out.items() if k.startswith("loss_"))
            sums["loss"] = sums.get("loss", 0.0) + w * total.item()
            for k, v in out.items():
                if not k.startswith("loss_"):
                    sums[k] = sums.get(k, 0.0) + w * v.item()
    return sums


def predict(forward_model, data: TensorDict) -> TensorDict:
    """The forward model's predictions over ``data`` in chunks, without gradients."""
    outs = []
    with torch.no_grad():
        for start in range(0, data.shape[0], EVAL_CHUNK):
            part = data[start : start + EVAL_CHUNK].select(keys.STATE, keys.ACTION).copy()
            outs.append(forward_model(part).select(keys.PRED_TOUCH, keys.PRED_POSE))
    return torch.cat(outs)


def train_forward_model(cfg: DictConfig) -> dict:
    """Train a forward model on ``cfg.dataset``; returns the ``metrics.json`` content."""
    if cfg.batch_size < 1:
        raise UserError(f"batch_size={cfg.batch_size} must be >= 1 (thesis: 128 or 256)")
    out_dir = Path(cfg.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(int(cfg.get("torch_threads") or os.cpu_count() or 1))
    datasets = [cfg.dataset] if isinstance(cfg.dataset, str) else list(cfg.dataset)
    with named("dataset", cfg.dataset):
        rows, data_meta = load_transitions(datasets)
    rows = subset(rows.select(keys.STATE, keys.ACTION, keys.NEXT_TOUCH, keys.NEXT_POSE), cfg.get("max_transitions"), cfg.seed)
    split = split_indices(rows.shape[0], test_fraction=cfg.test_fraction, val_fraction=cfg.val_fraction, seed=cfg.seed)
    train, val, test = rows[split["train"]], rows[split["val"]], rows[split["test"]]

    state_dim, action_dim = rows[keys.STATE].shape[-1], rows[keys.ACTION].shape[-1]
    head = "contact" if cfg.loss == "contact" else "thesis"
    hparams = {
        "state_dim": int(state_dim),
        "action_dim": int(action_dim),
        "latent_dim": int(cfg.latent_dim),
        "head": head,
        "encoder_hidden": [int(h) for h in cfg.encoder_hidden],
        "decoder_hidden": [int(h) for h in cfg.decoder_hidden],
    }
    fm = make_forward_model(**hparams)
    pos = train[keys.NEXT_POSE][:, :3]
    pos_scale = pos.std(0).clamp_min(POS_SCALE_FLOOR)
    set_normalization(
        fm,
        state_loc=train[keys.STATE].mean(0),
        state_scale=train[keys.STATE].std(0).clamp_min(STATE_SCALE_FLOOR),
        pos_loc=pos.mean(0),
        pos_scale=pos_scale,
    )
    loss_module = ForwardModelLoss(fm, loss=cfg.loss, beta=cfg.beta, pos_scale=pos_scale)
    optimizer = torch.optim.Adam(fm.parameters(), lr=cfg.lr, betas=tuple(cfg.betas))
    logger = RunLogger(out_dir, enabled=cfg.get("tensorboard", True))
    logger.text("config", OmegaConf.to_yaml(cfg))
    ckpt_path = out_dir / "forward_model.pt"
    meta = {
        "hparams": hparams,
        "layout": data_meta["layout"],
        "loss": cfg.loss,
        "dataset": data_meta["paths"],
        "objects": data_meta.get("transitions_per_object"),
        "tasks": data_meta.get("tasks"),
        "touch": data_meta.get("info", {}).get("touch", "continuous"),
        "sizes": {k: int(v.shape[0]) for k, v in split.items()},
        "seed": int(cfg.seed),
        "config": OmegaConf.to_yaml(cfg),
    }

    best, best_epoch, best_state, bad = math.inf, -1, None, 0
    n_train, bs = train.shape[0], int(cfg.batch_size)
    started = time.perf_counter()
    history = []
    bar = tqdm(range(int(cfg.max_epochs)), unit="epoch", desc=f"forward model d={cfg.latent_dim} b={bs} {cfg.loss}", disable=not cfg.progress)
    for epoch in bar:
        fm.train()
        # Minibatches by slicing a permutation of in-memory tensors: a DataLoader or replay buffer
        # would only add per-batch overhead to what is one gather per step.
        perm = torch.randperm(n_train)
        sums, steps = {}, 0
        for start in range(0, n_train, bs):
            batch = train[perm[start : start + bs]]
            out = loss_module(batch)
            total = sum(v for k, v in out.items() if k.startswith("loss_"))
            optimizer.zero_grad()
            total.backward()
            optimizer.step()
            sums["loss"] = sums.get("loss", 0.0) + total.item()
            steps += 1
        fm.eval()
        train_loss = sums["loss"] / steps
        val_terms = _evaluate(loss_module, val)
        history.append({"epoch": epoch, "train_loss": train_loss, "val_loss": val_terms["loss"]})
        logger.scalars({"fm/train_loss": train_loss, "fm/val_loss": val_terms["loss"],
                        **{f"fm/val/{k}": v for k, v in val_terms.items() if k != "loss"}}, epoch)
        if val_terms["loss"] < best:
            best, best_epoch, bad = val_terms["loss"], epoch, 0
            best_state = copy.deepcopy(fm.state_dict())
            # Saved at every improvement: a killed run leaves its best model so far, whole.
            save_forward_model(ckpt_path, fm, {**meta, "epoch": epoch, "val_loss": best})
        else:
            bad += 1
        bar.set_postfix(train=f"{train_loss:.4g}", val=f"{val_terms['loss']:.4g}", best=f"{best:.4g}@{best_epoch}")
        if bad >= cfg.patience:
            break
    bar.close()
    if best_state is None:
        raise UserError(f"no epoch of {len(history)} had a finite validation loss (a learning rate too large? lr={cfg.lr}); "
                        f"lower lr, e.g. lr=1e-3")
    fm.load_state_dict(best_state)
    fm.eval()
    test_terms = _evaluate(loss_module, test)
    preds = predict(fm, test)
    metrics = forward_model_metrics(preds[keys.PRED_TOUCH], test[keys.NEXT_TOUCH], preds[keys.PRED_POSE], test[keys.NEXT_POSE])
    result = {
        "metrics": metrics,
        "test_loss": test_terms,
        "best_epoch": best_epoch,
        "epochs": len(history),
        "stopped_early": bad >= cfg.patience,
        "val_loss": best,
        "latent_dim": int(cfg.latent_dim),
        "batch_size": bs,
        "loss": cfg.loss,
        "sizes": meta["sizes"],
        "dataset": data_meta["paths"],
        "seconds": time.perf_counter() - started,
        "checkpoint": str(ckpt_path),
        "history": history,
    }
    save_forward_model(ckpt_path, fm, {**meta, "epoch": best_epoch, "val_loss": best, "metrics": metrics})
    write_json_atomic(out_dir / "metrics.json", result)
    logger.scalars({f"fm/test/{k}": v for k, v in metrics.items()}, best_epoch)
    logger.close()
    print(f"\nforward model d={cfg.latent_dim} batch={bs} loss={cfg.loss}: best epoch {best_epoch} of {len(history)}, "
          f"{result['seconds']:.0f} s")
    print(format_metrics([result]))
    print(f"checkpoint: {ckpt_path}\nmetrics: {out_dir / 'metrics.json'}\n  tensorboard --logdir {out_dir}")
    return result


def evaluate_forward_model(checkpoint: str | Path, dataset: str | Path | list, *, split: str = "test") -> dict[str, float]:
    """Table 4.6's metrics of a saved forward model on a dataset.

    ``split="test"`` rebuilds the held-out test set the model was trained with (same dataset, the
    seed and fractions recorded in the checkpoint); ``split="all"`` uses every row (another dataset,
    e.g. transitions of a trained controller).
    """
    fm, meta = load_forward_model(checkpoint)
    rows, data_meta = load_transitions([dataset] if isinstance(dataset, (str, Path)) else list(dataset))
    if [list(x) for x in data_meta["layout"]] != [list(x) for x in meta["layout"]]:
        raise UserError(f"{dataset} has state layout {data_meta['layout']}, the model was trained on {meta['layout']}")
    if split == "test":
        cfg = OmegaConf.create(meta["config"])
        rows = subset(rows, cfg.get("max_transitions"), cfg.seed)
        if rows.shape[0] != sum(meta["sizes"].values()):
            raise ValueError(
                f"split='test' needs the dataset the model was trained on ({sum(meta['sizes'].values())} rows); "
                f"{dataset} has {rows.shape[0]}: pass split='all' for another dataset"
            )
        rows = rows[split_indices(rows.shape[0], test_fraction=cfg.test_fraction, val_fraction=cfg.val_fraction, seed=cfg.seed)["test"]]
    elif split != "all":
        raise UserError(f"split={split!r}: choose 'test' or 'all'")
    fm.eval()
    preds = predict(fm, rows)
    return forward_model_metrics(preds[keys.PRED_TOUCH], rows[keys.NEXT_TOUCH], preds[keys.PRED_POSE], rows[keys.NEXT_POSE])


def format_metrics(results: list[dict]) -> str:
    """Table 4.6's layout (one row per model) as Markdown."""
    def cell(m, name, digits):
        std = m.get(f"{name}_std")
        return f"{m[name]:.{digits}f}" + (f" ± {std:.{digits}f}" if std is not None else "")

    header = ["loss", "batch size", "latent d", "(a) touch error", "(b) active touch error", "(c) angle (deg)",
              "(d) position (mm)", "contact precision", "contact recall", "best epoch / epochs"]
    rows = []
    for r in sorted(results, key=lambda r: (r["loss"], r["batch_size"], r["latent_dim"])):
        m = r["metrics"]
        rows.append([r["loss"], r["batch_size"], r["latent_dim"], cell(m, "touch_error", 2), cell(m, "touch_error_active", 2),
                     cell(m, "angle_deg", 1), cell(m, "position_mm", 1), f"{m['contact_precision']:.3f}",
                     f"{m['contact_recall']:.3f}", f"{r['best_epoch']}/{r['epochs']}"])
    return markdown_table(header, rows)


def summarize_fm(sweep_dir: str | Path) -> list[dict]:
    """Collect every ``metrics.json`` under ``sweep_dir`` into ``fm_summary.md`` and ``.json``."""
    sweep_dir = Path(sweep_dir)
    results = [json.loads(p.read_text()) for p in sorted(sweep_dir.rglob("metrics.json"))]
    if not results:
        raise FileNotFoundError(f"no metrics.json under {sweep_dir}: have the recipes.train_fm runs finished?")
    table = format_metrics(results)
    write_text_atomic(sweep_dir / "fm_summary.md", table + "\n")
    write_json_atomic(sweep_dir / "fm_summary.json", [{k: v for k, v in r.items() if k != "history"} for r in results])
    print(table)
    return results
