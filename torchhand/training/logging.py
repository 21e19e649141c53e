"""TensorBoard logging with the project's stable scalar names (STYLE.md rule 12)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig, OmegaConf


def flat_config(cfg: DictConfig) -> dict:
    """The resolved config as ``{"a/b": value}`` with TensorBoard-friendly values."""
    out = {}

    def walk(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, f"{prefix}{k}/" if prefix or k else k)
        else:
            key = prefix.rstrip("/")
            out[key] = node if isinstance(node, (int, float, str, bool)) else str(node)

    walk(OmegaConf.to_container(cfg, resolve=True), "")
    return out


class RunLogger:
    """A ``SummaryWriter`` in the run directory, or nothing when logging is off.

    ``purge_step`` (the frames a resumed run starts from) drops what a killed run wrote past its
    last checkpoint, so curves continue cleanly.
    """

    def __init__(self, run_dir: str | Path, enabled: bool = True, purge_step: int | None = None):
        self.writer = None
        if enabled:
            from torch.utils.tensorboard import SummaryWriter

            self.writer = SummaryWriter(log_dir=str(run_dir), purge_step=purge_step or None)

    def scalars(self, values: dict[str, float], step: int) -> None:
        if self.writer is not None:
            for name, value in values.items():
                self.writer.add_scalar(name, value, step)

    def gif(self, name: str, data: bytes, shape: tuple[int, ...], step: int) -> None:
        """An animated GIF as a TensorBoard image (what ``add_video`` writes, without moviepy)."""
        if self.writer is not None:
            from tensorboard.compat.proto.summary_pb2 import Summary

            image = Summary.Image(height=int(shape[0]), width=int(shape[1]), colorspace=3, encoded_image_string=data)
            self.writer._get_file_writer().add_summary(Summary(value=[Summary.Value(tag=name, image=image)]), step)

    def text(self, name: str, value: str) -> None:
        if self.writer is not None:
            self.writer.add_text(name, f"```\n{value}\n```")

    def hparams(self, cfg: DictConfig, metrics: dict[str, float]) -> None:
        if self.writer is not None:
            self.writer.add_hparams(flat_config(cfg), metrics, run_name=".")

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
