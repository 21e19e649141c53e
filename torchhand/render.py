"""Videos of the hand: MuJoCo's offscreen renderer over a native-backend env, touch sensors lit.

Offscreen rendering needs an OpenGL context but no display or GPU: ``MUJOCO_GL=egl`` (Mesa's EGL
with its software rasterizer: Debian/Ubuntu packages ``libegl1`` and ``libgl1-mesa-dri``) or
``MUJOCO_GL=osmesa`` (package ``libosmesa6``). Set it before mujoco is imported; ``recipes.render``
defaults it to ``egl``.

Touch sites are coloured as gymnasium-robotics' touch envs do (``touch_visualisation="on_touch"``):
red while the sensor reads a contact, transparent otherwise.
"""

from __future__ import annotations

import copy
from pathlib import Path

import mujoco
import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from torchhand import keys

TOUCH_ON = np.array([1.0, 0.0, 0.0, 0.5], dtype=np.float32)  # gymnasium-robotics' touch_color
TOUCH_OFF = np.array([0.0, 0.5, 0.0, 0.0], dtype=np.float32)  # its notouch_color


class HandRenderer:
    """Renders frames of an unbatched native-backend env's hand (``env.base_env``).

    Args:
        env: a torchhand env on the native backend (``make_env(..., backend="native")``, no ``num_envs``).
        width, height: frame size in pixels (the model's offscreen buffer bounds them: 640 x 480).
        camera: a camera name or id of the model; ``None``: MuJoCo's free camera, aimed at the palm.
    """

    def __init__(self, env, *, width: int = 480, height: int = 360, camera: str | int | None = None):
        base = env.base_env
        if not hasattr(base, "to_mjdata") or base.batch_size.numel() != 1:
            raise ValueError("rendering needs an unbatched native-backend env: make_env(..., backend='native') without num_envs")
        self.env, self.base = env, base
        self.model = copy.deepcopy(base.hand.model)  # its own copy: the touch colours are set per frame
        self.data = mujoco.MjData(self.model)
        try:
            self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        except Exception as err:  # no OpenGL context: say how to get one
            raise RuntimeError(
                f"MuJoCo cannot render offscreen here ({type(err).__name__}: {err}). Install an OpenGL library and pick it "
                f"before mujoco is imported: MUJOCO_GL=egl (Debian: apt install libegl1 libgl1-mesa-dri) or "
                f"MUJOCO_GL=osmesa (apt install libosmesa6)"
            ) from None
        hand = base.hand
        self.touch_sites = np.array([self.model.sensor_objid[self.model.sensor(n).id] for n in hand.touch_names])
        self.camera = camera if camera is not None else self._free_camera()
        self._aimed = False

    def _free_camera(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, cam)
        mujoco.mj_forward(self.model, self.data)
        cam.lookat[:] = self.data.site_xpos[self.base.hand.object_site]
        cam.distance, cam.azimuth, cam.elevation = 0.5, 180.0, -30.0
        return cam

    def frame(self, touch: torch.Tensor | None = None) -> np.ndarray:
        """The current state of the env as an RGB array [height, width, 3], touch sites lit."""
        self.base.to_mjdata(0, self.data)
        if isinstance(self.camera, mujoco.MjvCamera) and not self._aimed:  # at the object where it starts
            self.camera.lookat[:] = self.data.site_xpos[self.base.hand.object_site]
            self._aimed = True
        if touch is not None:
            on = touch.reshape(-1).cpu().numpy() > 0
            self.model.site_rgba[self.touch_sites] = np.where(on[:, None], TOUCH_ON, TOUCH_OFF)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def episodes(self, policy, episodes: int, *, max_steps: int = 100_000) -> list[np.ndarray]:
        """Frames of ``episodes`` episodes of ``policy`` (``None``: random actions; deterministic otherwise)."""
        frames: list[np.ndarray] = []
        # A loop of our own, not env.rollout(callback=...): a frame after every step, the last included.
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            for _ in range(episodes):
                td = self.env.reset()
                frames.append(self.frame(td.get(keys.TOUCH)))
                for _ in range(max_steps):
                    td = policy(td) if policy is not None else self.env.rand_action(td)
                    td = self.env.step(td)
                    frames.append(self.frame(td.get(("next", keys.TOUCH))))
                    if td.get(("next", keys.DONE)).any():
                        break
                    td = step_mdp(td)
        return frames

    def close(self) -> None:
        self.renderer.close()


def write_video(frames: list[np.ndarray], path: str | Path, *, fps: int = 25) -> Path:
    """Write ``frames`` to ``path`` (``.mp4`` with imageio-ffmpeg, ``.gif`` with Pillow), atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not frames:
        raise ValueError("no frames to write")
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    if path.suffix == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0, optimize=False)
    elif path.suffix == ".mp4":
        import imageio.v2 as imageio

        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=7, macro_block_size=8) as writer:
            for f in frames:
                writer.append_data(f)
    else:
        raise ValueError(f"{path}: write .mp4 or .gif")
    tmp.replace(path)
    return path


def render_from_cfg(cfg) -> list[Path]:
    """``recipes.render``: episodes of a checkpoint's policy (or a random one) as MP4 and GIF."""
    from torchhand.envs.make import make_env
    from torchhand.training.checkpoint import run_dir_of
    from torchhand.training.policy import load_policy

    if cfg.episodes < 1:
        raise ValueError(f"episodes={cfg.episodes} must be >= 1")
    if cfg.checkpoint:
        env, policy, payload = load_policy(cfg.checkpoint, object=cfg.object, seed=cfg.seed, batched=False)
        name = f"{payload['meta']['task']}_{cfg.object or payload['meta']['object']}"
        out_dir = Path(cfg.out) if cfg.out else run_dir_of(cfg.checkpoint) / "videos"
    else:
        env, policy = make_env(cfg.task, cfg.object or "cube", seed=cfg.seed), None
        name = f"{cfg.task}_{cfg.object or 'cube'}_random"
        out_dir = Path(cfg.out) if cfg.out else Path("videos")
    renderer = HandRenderer(env, width=cfg.width, height=cfg.height, camera=cfg.camera)
    frames = renderer.episodes(policy, cfg.episodes, max_steps=cfg.max_steps)
    renderer.close()
    written = [write_video(frames, out_dir / f"{name}.mp4", fps=cfg.fps)]
    if cfg.gif:
        written.append(write_video(frames[:: cfg.gif_stride], out_dir / f"{name}.gif", fps=max(1, cfg.fps // cfg.gif_stride)))
    for p in written:
        print(f"written {p} ({len(frames)} frames, {cfg.episodes} episodes)")
    return written
