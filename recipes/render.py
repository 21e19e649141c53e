"""Videos of the hand acting: ``python -m recipes.render checkpoint=PATH object=egg episodes=3``.

Writes an MP4 and a GIF (touch sensors lit red on contact) with MuJoCo's offscreen renderer; no
display or GPU needed (``MUJOCO_GL=egl``, the default here, or ``osmesa``; see torchhand/render.py).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: offscreen, no display

import hydra  # noqa: E402
from omegaconf import DictConfig  # noqa: E402

from torchhand.render import render_from_cfg  # noqa: E402


@hydra.main(version_base="1.3", config_path="../conf/render", config_name="render")
def main(cfg: DictConfig) -> None:
    render_from_cfg(cfg)


if __name__ == "__main__":
    main()
