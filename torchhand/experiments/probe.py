"""What a representation keeps: linear read-outs of the object's pose and the contacts from it.

For experiment 7's question (does a learned code help the policy?) the first thing to know is
what the code still holds. A linear read-out (ridge regression; logistic for the contacts) from the features (the raw state, the shipped
forward model's frozen code, or the encoder a training run fine-tuned) to

- the object position (3; R^2, averaged over x, y, z),
- its orientation (the 9 entries of its rotation matrix: continuous, and the same for q and -q;
  R^2 averaged over them),
- the contacts of the 92 sensors (reading > 0; a class-balanced logistic regression per sensor,
  balanced accuracy averaged over the sensors that are both on and off in the test split),

fitted on a training split and scored on the held-out rest of the same random-policy rollouts.
Linear on purpose: what a linear read-out finds, the policy's first layer can use; what it cannot
find is not there in usable form (the usual probing protocol, e.g. Alain and Bengio 2016).

    python -m torchhand.experiments.probe --object egg --frames 20000 [--checkpoint RUN/checkpoints/last.pt ...]

prints a table and writes ``probe.json`` (``--out``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from torchhand import keys
from torchhand.geometry import quat_to_matrix


def _design(x: torch.Tensor) -> torch.Tensor:
    return torch.cat([x, torch.ones(*x.shape[:-1], 1, dtype=x.dtype)], dim=-1)


def ridge_fit(x: torch.Tensor, y: torch.Tensor, *, ridge: float = 1e-3) -> torch.Tensor:
    """Weights ``w`` of ``y ~ [x, 1] @ w`` minimizing squared error + ``ridge * |w|^2`` (bias not
    penalized), on standardized inputs (so one ``ridge`` fits features of any scale)."""
    a = _design(x.double())
    penalty = ridge * torch.eye(a.shape[-1], dtype=a.dtype) * a.shape[0]
    penalty[-1, -1] = 0.0
    return torch.linalg.solve(a.T @ a + penalty, a.T @ y.double())


def logistic_fit(x: torch.Tensor, y: torch.Tensor, *, ridge: float = 1e-3, steps: int = 200):
    """A class-balanced logistic regression per column of the boolean ``y`` [N, K] on ``x`` [N, F]
    (L-BFGS; positives and negatives weighted so each class counts half, as contacts are rare);
    returns ``x -> logits``."""
    a = _design(x.double())
    target = y.double()
    rate = target.mean(0).clamp(1e-6, 1 - 1e-6)
    weight = torch.where(y, 0.5 / rate, 0.5 / (1 - rate))
    w = torch.zeros(a.shape[-1], y.shape[-1], dtype=a.dtype, requires_grad=True)
    opt = torch.optim.LBFGS([w], max_iter=steps, line_search_fn="strong_wolfe")

    def closure():
        opt.zero_grad()
        loss = (torch.nn.functional.binary_cross_entropy_with_logits(a @ w, target, weight=weight)
                + ridge * w[:-1].pow(2).sum() / y.shape[-1])
        loss.backward()
        return loss

    opt.step(closure)
    weights = w.detach()
    return lambda z: _design(z.double()) @ weights


def r2(pred: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """Coefficient of determination per column (1: perfect, 0: no better than the test mean)."""
    resid = (y - pred).pow(2).sum(0)
    total = (y - y.mean(0)).pow(2).sum(0).clamp_min(1e-12)
    return 1.0 - resid / total


def probe(features: torch.Tensor, pose: torch.Tensor, contacts: torch.Tensor, *, train_frac: float = 0.8,
          ridge: float = 1e-3, seed: int = 0) -> dict[str, float]:
    """Linear read-outs of position, orientation and contacts from ``features`` [N, F].

    Examples:
        >>> g = torch.Generator().manual_seed(0)
        >>> pose = torch.randn(400, 7, generator=g)
        >>> contacts = torch.rand(400, 5, generator=g) > 0.5
        >>> rotation = quat_to_matrix(torch.nn.functional.normalize(pose[:, 3:], dim=-1)).flatten(-2)
        >>> held = torch.cat([pose[:, :3], rotation, contacts.float()], -1)  # what a perfect code keeps
        >>> keeps = held @ torch.randn(17, 30, generator=g)  # ... linearly mixed
        >>> out = probe(keeps, pose, contacts)
        >>> round(out["position_r2"], 3), round(out["orientation_r2"], 3), out["contact_balanced_accuracy"]
        (1.0, 1.0, 1.0)
        >>> probe(torch.randn(400, 30, generator=g), pose, contacts)["position_r2"] < 0.1  # noise keeps nothing
        True
    """
    n = features.shape[0]
    order = torch.randperm(n, generator=torch.Generator().manual_seed(seed))
    cut = int(n * train_frac)
    tr, te = order[:cut], order[cut:]
    x = features.double()
    loc, scale = x[tr].mean(0), x[tr].std(0).clamp_min(1e-8)
    x = (x - loc) / scale
    rotation = quat_to_matrix(torch.nn.functional.normalize(pose[:, 3:].double(), dim=-1)).flatten(-2)
    targets = {"position": pose[:, :3].double(), "orientation": rotation}
    out = {}
    for name, y in targets.items():
        w = ridge_fit(x[tr], y[tr], ridge=ridge)
        out[f"{name}_r2"] = float(r2(_design(x[te]) @ w, y[te]).mean())
    said = logistic_fit(x[tr], contacts[tr], ridge=ridge)(x[te]) > 0
    truth = contacts[te].bool()
    both = truth.any(0) & (~truth).any(0)  # sensors on and off in the test split: balanced accuracy is defined
    tpr = (said & truth).sum(0) / truth.sum(0).clamp_min(1)
    tnr = (~said & ~truth).sum(0) / (~truth).sum(0).clamp_min(1)
    out["contact_balanced_accuracy"] = float(((tpr + tnr) / 2)[both].mean()) if both.any() else float("nan")
    out["contact_sensors_scored"] = int(both.sum())
    out["samples_test"] = int(te.numel())
    return out


def collect(object: str, frames: int, *, seed: int = 0, num_envs: int = 64, task: str = "explore"):
    """Random-policy rollouts on ``object``: the raw named observations (a TensorDict [N])."""
    from torchhand import make_env

    env = make_env(task, object, synergy="full20", num_envs=num_envs, seed=seed)
    torch.manual_seed(seed)
    steps = max(1, frames // num_envs)
    with torch.no_grad():
        td = env.rollout(steps, break_when_any_done=False)
    return td.reshape(-1)


def encoders(checkpoints=()) -> dict:
    """``name -> (layout, state -> code)``: the shipped model's frozen encoder, and each given
    training run's fine-tuned one (``fm.mode`` finetune/auxiliary/self_predictive)."""
    from omegaconf import OmegaConf

    from torchhand.training import load_checkpoint
    from torchhand.training.envs import fm_source
    from torchhand.transforms import ForwardModelEncoding

    shipped = ForwardModelEncoding("default")
    found = {"frozen (shipped)": (shipped.layout, shipped.encoder)}
    for path in checkpoints:
        payload = load_checkpoint(path)
        cfg = OmegaConf.create(payload["meta"]["config"])
        mode = payload["meta"].get("fm_mode")
        if mode is None:
            raise ValueError(f"{path}: not a run with a trainable encoder (fm.mode finetune, auxiliary or self_predictive)")
        encoder = ForwardModelEncoding(fm_source(cfg))
        prefix = next(k.removesuffix("bottleneck.net.0.weight") for k in payload["modules"]["actor"] if k.endswith("bottleneck.net.0.weight"))
        state = {k.removeprefix(prefix + "bottleneck."): v for k, v in payload["modules"]["actor"].items() if k.startswith(prefix + "bottleneck.")}
        encoder.encoder.load_state_dict(state)
        found[_label(Path(path), mode, found)] = (encoder.layout, encoder.encoder)
    return found


def _label(path: Path, mode: str, taken) -> str:
    """``"auxiliary (lift_auxiliary_state_cube/seed0)"`` for ``RUN/seed0/checkpoints/last.pt``: the run
    and the seed, since seeds of different runs share ``seedN`` (the whole path where even that repeats)."""
    where = path.parent.parent if path.parent.name == "checkpoints" else path
    label = f"{mode} ({where.parent.name}/{where.name})"
    return label if label not in taken else f"{mode} ({path})"


def run_probe(object: str, frames: int, checkpoints=(), *, seed: int = 0) -> dict:
    data = collect(object, frames, seed=seed)
    pose, contacts = data[keys.OBJECT_POSE], data[keys.TOUCH] > 0
    found = encoders(checkpoints)
    layout = found["frozen (shipped)"][0]
    state = torch.cat([data[k].float() for k, _ in layout], -1)
    rows = {"raw state": probe(state, pose, contacts, seed=seed)}
    for name, (lay, enc) in found.items():
        with torch.no_grad():
            code = enc(torch.cat([data[k].float() for k, _ in lay], -1))
        rows[name] = probe(code, pose, contacts, seed=seed)
    return {"object": object, "frames": int(data.shape[0]), "seed": seed, "rows": rows}


def format_table(result: dict) -> str:
    lines = [f"linear probes on {result['object']}, {result['frames']} random-policy frames (80 % fit, 20 % scored)", "",
             "| features | position R^2 | orientation R^2 | contact balanced accuracy |", "|---|---|---|---|"]
    for name, r in result["rows"].items():
        lines.append(f"| {name} | {r['position_r2']:.3f} | {r['orientation_r2']:.3f} | {r['contact_balanced_accuracy']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="egg")
    parser.add_argument("--frames", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint", action="append", default=[], help="a run with a trainable encoder (repeatable)")
    parser.add_argument("--out", default="probe.json")
    args = parser.parse_args(argv)
    result = run_probe(args.object, args.frames, args.checkpoint, seed=args.seed)
    print(format_table(result))
    from torchhand.atomic import write_json_atomic

    write_json_atomic(Path(args.out), result)
    print(f"\nwritten {args.out}")


if __name__ == "__main__":
    main()
