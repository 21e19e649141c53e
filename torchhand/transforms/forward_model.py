"""ForwardModelEncoding: the policy sees the forward model's latent code (thesis Figure 3.2)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import Bounded, Composite
from torchrl.envs import Transform

from torchhand import keys
from torchhand.transforms.state import DEFAULT_LAYOUT

#: The model trained by this package's pipeline and shipped with it (see its PROVENANCE.md).
DEFAULT_FM = Path(__file__).resolve().parents[1] / "models" / "default_fm" / "forward_model.pt"


def resolve_fm_path(model: str | Path) -> Path:
    """``"default"`` -> the shipped checkpoint; anything else is a path."""
    return DEFAULT_FM if str(model) == "default" else Path(model)


class ForwardModelEncoding(Transform):
    """Policy sees ``latent``: the frozen forward-model encoder's code of the state; env receives
    nothing new (observation-only).

    The encoder reads the named observations of the layout it was trained on (``touch``,
    ``touch_prev``, ``object_pose``, ...) and concatenates them itself, so it sees the raw state
    whatever normalization or extra entries (the rotate goal) the env's own ``state`` has. It runs
    under ``torch.no_grad`` with its weights frozen, on the env's device (it moves with the env).

    Args:
        model: ``"default"`` (the model shipped with torchhand), a checkpoint path written by
            ``recipes.train_fm``, a forward model from
            :func:`~torchhand.models.forward_model.make_forward_model`, or its encoder.
        layout: ``[(key, width), ...]`` the encoder was trained on: read from a checkpoint; for a
            module, this argument (default: the thesis state of eq. 3.3, 245-D).
        append_keys: observations appended, unencoded, after the code in ``latent`` (``make_env``
            passes ``goal_quat`` for rotate: the goal is not something the model encodes).
        out_key: where the code goes.

    Raises:
        ValueError: at spec time, if the env does not observe the layout the model was trained on
            (names every missing key and every width that differs).

    Examples:
        >>> from torchhand import make_env
        >>> from torchhand.models.forward_model import make_forward_model
        >>> env = make_env("lift", "egg", seed=0)
        >>> _ = env.append_transform(ForwardModelEncoding(make_forward_model(245, 20, latent_dim=10)))
        >>> env.reset()["latent"].shape, env.observation_spec["latent"].shape
        (torch.Size([10]), torch.Size([10]))
    """

    def __init__(
        self,
        model: str | Path | nn.Module = "default",
        *,
        layout: Sequence[tuple[str, int]] | None = None,
        append_keys: Sequence[str] = (),
        out_key: str = keys.LATENT,
    ):
        self.meta: dict = {}
        if isinstance(model, (str, Path)):
            from torchhand.models.forward_model import load_forward_model

            path = resolve_fm_path(model)
            if not path.is_file():
                raise FileNotFoundError(
                    f"no forward-model checkpoint at {path}: train one with `python -m recipes.train_fm dataset=PATH` "
                    f"(its forward_model.pt), or pass fm='default' for the model shipped with torchhand"
                )
            fm, self.meta = load_forward_model(path)
            self.meta["path"] = str(path)
            layout = [tuple(entry) for entry in self.meta["layout"]]
            model = fm
        encoder = _encoder_net(model)
        if layout is None:
            from torchhand.envs.model import hand_model

            widths = {**hand_model("cube").observation_widths}
            widths[keys.TOUCH_PREV] = widths[keys.TOUCH]
            layout = [(k, int(widths[k])) for k in DEFAULT_LAYOUT]
        self.layout = [(str(k), int(w)) for k, w in layout]
        in_dim = encoder.in_dim if hasattr(encoder, "in_dim") else None
        if in_dim is not None and in_dim != sum(w for _, w in self.layout):
            raise ValueError(
                f"the encoder takes a {in_dim}-D state but layout {self.layout} is {sum(w for _, w in self.layout)}-D; "
                f"pass the layout it was trained on"
            )
        self.append_keys = [str(k) for k in append_keys]
        in_keys = [k for k, _ in self.layout] + [k for k in self.append_keys if k not in dict(self.layout)]
        super().__init__(in_keys=in_keys, out_keys=[out_key])
        self.out_key = out_key
        self.encoder = encoder
        self.encoder.requires_grad_(False)
        self.encoder.eval()
        self.latent_dim = int(_latent_dim(encoder))

    def train(self, mode: bool = True):
        # The encoder stays in eval mode whatever the env is switched to: it is frozen.
        super().train(mode)
        self.encoder.eval()
        return self

    def set_container(self, container) -> None:
        super().set_container(container)
        # Check as soon as the transform joins an env, not at the first spec read, so the error
        # points at the line that added it.
        parent = self.parent
        if parent is not None:
            self.check_layout(parent.observation_spec)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        with torch.no_grad():
            code = encode(self.encoder, [next_tensordict.get(k) for k, _ in self.layout],
                          [next_tensordict.get(k) for k in self.append_keys])
        next_tensordict.set(self.out_key, code)
        return next_tensordict

    def _reset(self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict_reset)

    def check_layout(self, observation_spec: Composite) -> None:
        """Raise a ``ValueError`` naming what the env observes differently from the model's layout."""
        problems = []
        for key, width in self.layout:
            if key not in observation_spec.keys(True):
                problems.append(f"{key!r} [{width}]: not observed by this env")
            elif int(observation_spec[key].shape[-1]) != width:
                problems.append(f"{key!r}: the model was trained on {width} entries, this env has {int(observation_spec[key].shape[-1])}")
        for key in self.append_keys:
            if key not in observation_spec.keys(True):
                problems.append(f"{key!r}: append_keys names it, but this env does not observe it")
        if problems:
            source = self.meta.get("path", "the forward model")
            raise ValueError(
                f"{source} does not fit this env's observations:\n  " + "\n  ".join(problems)
                + f"\nit was trained on the state layout {self.layout}; build the env with that layout "
                f"(StateConcat in_keys / touch mode) or train a forward model on data from this env"
            )

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        self.check_layout(observation_spec)
        ref = observation_spec[self.layout[0][0]]
        width = self.latent_dim + sum(int(observation_spec[k].shape[-1]) for k in self.append_keys)
        observation_spec[self.out_key] = Bounded(
            -1.0, 1.0, shape=(*observation_spec.shape, width), dtype=torch.float32, device=ref.device
        )
        return observation_spec

    def extra_repr(self) -> str:
        return f"latent_dim={self.latent_dim}, layout={[k for k, _ in self.layout]}, append_keys={self.append_keys}"


def encode(encoder: nn.Module, layout_obs: Sequence[torch.Tensor], appended: Sequence[torch.Tensor] = ()) -> torch.Tensor:
    """``[code, appended...]``: the encoder on the layout's observations concatenated in float32 (as
    the forward model was trained), then the appended observations in the code's dtype. The one
    definition of the policy's input, frozen (:class:`ForwardModelEncoding`) or trained
    (``fm.mode=finetune|auxiliary|self_predictive``)."""
    code = encoder(torch.cat([o.float() for o in layout_obs], dim=-1))
    return torch.cat([code, *(o.to(code.dtype) for o in appended)], dim=-1) if appended else code


def _encoder_net(model: nn.Module) -> nn.Module:
    """The plain ``state -> code`` network of a forward model, its encoder, or any module."""
    if isinstance(model, TensorDictSequential):
        model = model.select_subsequence(out_keys=[keys.LATENT])
        model = model[0]
    if isinstance(model, TensorDictModule):
        model = model.module
    return model


def _latent_dim(encoder: nn.Module) -> int:
    net = getattr(encoder, "net", encoder)
    last = [m for m in net.modules() if isinstance(m, nn.Linear)]
    if not last:
        raise ValueError("cannot tell the encoder's output size: pass a forward model from make_forward_model")
    return last[-1].out_features
