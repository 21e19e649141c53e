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
from torchhand.errors import UserError
from torchhand.tasks.base import Task, task_of

TOUCH_ON = np.array([1.0, 0.0, 0.0, 0.5], dtype=np.float32)  # gymnasium-robotics' touch_color
TOUCH_OFF = np.array([0.0, 0.5, 0.0, 0.0], dtype=np.float32)  # its notouch_color
#: where the goal's copy of the object stands: beside the object's start, as gymnasium-robotics'
#: manipulate envs draw their target (``_render_callback``: 0.15 m along x, "so that the actual
#: object is not obscured")
GOAL_OFFSET = np.array([0.15, 0.0, 0.0])
GOAL_ALPHA = 0.4  # translucent: a goal, not a second object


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
            raise UserError("rendering needs an unbatched native-backend env: make_env(..., backend='native') without num_envs")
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
        # the asset's "target" body (a free joint, a geom that collides with nothing): the goal's copy
        target = self.model.joint("target:joint")
        self._target_adr = int(self.model.jnt_qposadr[target.id])
        self._target_geoms = np.flatnonzero(self.model.geom_bodyid == self.model.body("target").id)
        self._target_rgba = self.model.geom_rgba[self._target_geoms].copy()
        self._target_pos = self.model.qpos0[self._target_adr:self._target_adr + 3] + GOAL_OFFSET
        self.camera = camera if camera is not None else self._free_camera()
        self._aimed = False

    def _free_camera(self) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(self.model, cam)
        mujoco.mj_forward(self.model, self.data)
        cam.lookat[:] = self.data.site_xpos[self.base.hand.object_site]
        cam.distance, cam.azimuth, cam.elevation = 0.5, 180.0, -30.0
        return cam

    def frame(self, touch: torch.Tensor | None = None, goal: torch.Tensor | None = None) -> np.ndarray:
        """The current state of the env as an RGB array [height, width, 3], touch sites lit, and
        ``goal`` (a quaternion, wxyz: rotate's ``goal_quat``) drawn as a translucent copy of the
        object beside it; without a goal the copy is hidden."""
        self.base.to_mjdata(0, self.data)
        rgba = self._target_rgba.copy()
        if goal is not None:
            a = self._target_adr
            self.data.qpos[a:a + 3] = self._target_pos
            self.data.qpos[a + 3:a + 7] = goal.reshape(-1).cpu().numpy()
            mujoco.mj_kinematics(self.model, self.data)
            rgba[:, 3] = GOAL_ALPHA
        else:
            rgba[:, 3] = 0.0
        self.model.geom_rgba[self._target_geoms] = rgba
        if isinstance(self.camera, mujoco.MjvCamera) and not self._aimed:  # at the object where it starts
            self.camera.lookat[:] = self.data.site_xpos[self.base.hand.object_site]
            self._aimed = True
        if touch is not None:
            on = touch.reshape(-1).cpu().numpy() > 0
            self.model.site_rgba[self.touch_sites] = np.where(on[:, None], TOUCH_ON, TOUCH_OFF)
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def episodes(self, policy, episodes: int, *, max_steps: int = 100_000, metric: bool = False) -> list[np.ndarray]:
        """Frames of ``episodes`` episodes of ``policy`` (``None``: random actions; deterministic otherwise).

        ``metric=True`` captions each frame, bottom left, with the task's metric of the episode so far
        (:func:`metric_caption`: a viewer of a rotate video counts the goals as they are reached)."""
        frames: list[np.ndarray] = []
        task = task_of(self.env) if metric else None

        def shot(td, nxt: tuple = ()) -> np.ndarray:
            frame = self.frame(td.get((*nxt, keys.TOUCH)), td.get((*nxt, keys.GOAL_QUAT), None))
            if task is None:
                return frame
            values.append(td.get((*nxt, task.metric_key)))
            # the reset's value only until the first step: an episode's metric is over its steps
            return _label(frame, metric_caption(task, values[1:] or values), bottom=True)

        # A loop of our own, not env.rollout(callback=...): a frame after every step, the last included.
        with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
            for _ in range(episodes):
                values: list[torch.Tensor] = []
                td = self.env.reset()
                frames.append(shot(td))
                for _ in range(max_steps):
                    td = policy(td) if policy is not None else self.env.rand_action(td)
                    td = self.env.step(td)
                    frames.append(shot(td, ("next",)))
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
        raise UserError(f"{path}: write .mp4 or .gif")
    tmp.replace(path)
    return path


def tile(panels: list[list[np.ndarray]], labels: list[str] | None = None) -> list[np.ndarray]:
    """Side-by-side frames of several clips (``panels``: one list of equal-size frames each), as long
    as the longest: a clip that ended holds its last frame. ``labels`` are written in each panel's
    top-left corner (Pillow's default font)."""
    if not panels or any(not p for p in panels):
        raise ValueError("tile needs at least one panel, each with at least one frame")
    if len({p[0].shape for p in panels}) != 1:
        raise ValueError(f"panels of different frame sizes: {[p[0].shape for p in panels]}; render them at one width and height")
    if labels is not None and len(labels) != len(panels):
        raise ValueError(f"{len(labels)} labels for {len(panels)} panels")
    if labels is not None:
        panels = [[_label(f, text) for f in p] for p, text in zip(panels, labels)]
    n = max(len(p) for p in panels)
    return [np.concatenate([p[min(i, len(p) - 1)] for p in panels], axis=1) for i in range(n)]


def metric_caption(task: Task | type[Task], values: list[torch.Tensor]) -> str:
    """The task's metric over an episode's per-step values so far, as a frame's caption
    (:attr:`~torchhand.tasks.base.Task.metric_label`, else its ``metric_name``).

    Examples:
        >>> from torchhand.tasks import LiftTask, RotateTask
        >>> metric_caption(RotateTask, [torch.tensor([0]), torch.tensor([1]), torch.tensor([1]), torch.tensor([2])])
        'goals: 2'
        >>> metric_caption(LiftTask, [torch.tensor([False]), torch.tensor([True]), torch.tensor([True])])
        'off the palm: 0.667'
    """
    value = float(task.episode_metric(torch.stack(values)).reshape(-1)[0])
    return f"{task.metric_label or task.metric_name}: {value:.3g}"


def _label(frame: np.ndarray, text: str, *, bottom: bool = False) -> np.ndarray:
    """``text`` white on black in the frame's top-left corner (bottom-left with ``bottom``)."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    left, top, right, low = draw.textbbox((0, 0), text)
    y = frame.shape[0] - (low - top) - 6 if bottom else 0
    draw.rectangle((0, y, right - left + 8, y + low - top + 6), fill=(0, 0, 0))
    draw.text((4 - left, y + 3 - top), text, fill=(255, 255, 255))
    return np.asarray(image)


def _checkpoints(cfg) -> list:
    """``checkpoint``: one path or ``zoo:<name>``, or a list of them (rendered side by side)."""
    from omegaconf import ListConfig

    if isinstance(cfg.checkpoint, (list, tuple, ListConfig)):
        if not cfg.checkpoint:
            raise UserError("checkpoint=[] names no checkpoint: give one (checkpoint=PATH) or several (checkpoint=[A,B])")
        return list(cfg.checkpoint)
    return [cfg.checkpoint] if cfg.checkpoint else []


def render_from_cfg(cfg) -> list[Path]:
    """``recipes.render``: episodes of a checkpoint's policy (or a random one) as MP4 and GIF.

    ``checkpoint=[A,B,C]`` renders each policy's episodes and writes them side by side, one panel
    per checkpoint labelled with its task and object (``out`` default ``./videos``), e.g. the
    README's GIF of three zoo policies.
    """
    from torchhand.make import make_env
    from torchhand.training.checkpoint import run_dir_of
    from torchhand.training.policy import load_policy

    if cfg.episodes < 1:
        raise UserError(f"episodes={cfg.episodes} must be >= 1")
    checkpoints = _checkpoints(cfg)
    panels, names = [], []
    for checkpoint in checkpoints or [None]:
        if checkpoint:
            env, policy, payload = load_policy(checkpoint, object=cfg.object, seed=cfg.seed, batched=False)
            names.append(f"{payload['meta']['task']}_{cfg.object or payload['meta']['object']}")
        else:
            env, policy = make_env(cfg.task, cfg.object or "cube", seed=cfg.seed), None
            names.append(f"{cfg.task}_{cfg.object or 'cube'}_random")
        renderer = HandRenderer(env, width=cfg.width, height=cfg.height, camera=cfg.camera)
        panels.append(renderer.episodes(policy, cfg.episodes, max_steps=cfg.max_steps, metric=cfg.get("metric", True)))
        renderer.close()
    if len(panels) == 1:
        frames, name = panels[0], names[0]
        default_dir = run_dir_of(checkpoints[0]) / "videos" if checkpoints else Path("videos")
    else:
        frames, name, default_dir = tile(panels, [n.replace("_", " ") for n in names]), "+".join(names), Path("videos")
    name = cfg.get("name") or name
    out_dir = Path(cfg.out) if cfg.out else default_dir
    mp4 = cfg.get("mp4", True)
    if not mp4 and not cfg.gif:
        raise UserError("mp4=false and gif=false write nothing: keep one of them")
    # the GIF keeps every gif_stride-th frame: each file's line says how many frames it holds
    clips = ([(out_dir / f"{name}.mp4", frames, cfg.fps)] if mp4 else []) + (
        [(out_dir / f"{name}.gif", frames[:: cfg.gif_stride], max(1, cfg.fps // cfg.gif_stride))] if cfg.gif else [])
    written = []
    for path, clip, fps in clips:
        written.append(write_video(clip, path, fps=fps))
        print(f"written {path} ({len(clip)} frames, {cfg.episodes} episodes{f' x {len(panels)} policies' if len(panels) > 1 else ''})")
    return written
