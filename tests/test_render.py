"""Videos: the renderer lights touch sites, and recipes.render writes an MP4 and a GIF offscreen."""

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from torchhand import make_env

ROOT = Path(__file__).resolve().parents[1]


#: MUJOCO_GL backend -> the shared library it loads (MuJoCo's own choice of names)
GL_LIBRARIES = {"egl": "EGL", "osmesa": "OSMesa", "glfw": "glfw"}


def gl_library_present() -> bool:
    """Whether the library of the configured offscreen backend is installed at all."""
    name = GL_LIBRARIES.get(os.environ.get("MUJOCO_GL", "egl"))
    return name is not None and ctypes.util.find_library(name) is not None


@pytest.fixture(scope="module")
def renderer():
    from torchhand.render import HandRenderer

    env = make_env("lift", "cube", seed=0)
    env.reset()
    if not gl_library_present():  # .ci/run installs libegl1 / libgl1-mesa-dri; elsewhere say what is missing
        pytest.skip(f"no OpenGL library for MUJOCO_GL={os.environ.get('MUJOCO_GL', 'egl')}: install libegl1 and libgl1-mesa-dri")
    # The library is there, so the renderer must work: any failure from here on is a failure.
    r = HandRenderer(env, width=160, height=120)
    yield r
    r.close()


def test_touch_sites_light_up(renderer):
    off = renderer.frame(torch.zeros(92))
    on = renderer.frame(torch.ones(92))
    assert off.shape == (120, 160, 3) and off.dtype == np.uint8
    red = (on[..., 0].astype(int) - on[..., 1]) > 100
    assert red.sum() > (off[..., 0].astype(int) - off[..., 1] > 100).sum() + 50  # lit sensors are red


def test_frames_carry_the_task_metric_of_the_episode_so_far(renderer, monkeypatch):
    import torchhand.render as render

    seen = []
    caption = render.metric_caption
    monkeypatch.setattr(render, "metric_caption", lambda task, values: seen.append(len(values)) or caption(task, values))
    plain = renderer.episodes(None, 1, max_steps=3)
    captioned = renderer.episodes(None, 1, max_steps=3, metric=True)
    assert seen == [1, 1, 2, 3]  # the reset's value, then the steps' values so far

    def black(frame):  # the caption's box: black, bottom left; the scene there is the green floor
        return (frame[-12:, :60].sum(-1) == 0).mean()

    assert len(plain) == len(captioned) == 4
    assert all(black(f) > 0.3 for f in captioned) and all(black(f) < 0.05 for f in plain)


def test_render_recipe_writes_mp4_and_gif(tmp_path, renderer):
    run_dir = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "recipes.train", "debug=smoke", "total_frames=1024", "eval_episodes=1",
                    f"hydra.run.dir={run_dir}"], cwd=ROOT, check=True, capture_output=True, timeout=600)
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-m", "recipes.render", f"checkpoint={run_dir / 'checkpoints' / 'last.pt'}",
                          "object=egg", "episodes=2", "max_steps=8", "width=160", "height=120"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    mp4, gif = run_dir / "videos" / "lift_egg.mp4", run_dir / "videos" / "lift_egg.gif"
    assert mp4.stat().st_size > 1000 and mp4.read_bytes()[4:8] == b"ftyp"
    assert gif.read_bytes()[:6] == b"GIF89a"
    assert "18 frames, 2 episodes" in out.stdout  # reset frame + 8 steps, twice


def test_eval_video_goes_to_the_run_and_tensorboard(tmp_path, renderer):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    subprocess.run([sys.executable, "-m", "recipes.train", "debug=smoke", "total_frames=1024", "eval_episodes=1",
                    "eval.video=true", f"hydra.run.dir={tmp_path}"], cwd=ROOT, check=True, capture_output=True, timeout=600, env=env)
    assert list((tmp_path / "videos").glob("eval_*.mp4")) and list((tmp_path / "videos").glob("eval_*.gif"))
    acc = EventAccumulator(str(tmp_path), size_guidance={"images": 0})
    acc.Reload()
    assert "eval/video" in acc.Tags()["images"]
    assert acc.Images("eval/video")[0].encoded_image_string[:6] == b"GIF89a"


def test_render_a_zoo_policy(tmp_path, renderer):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-m", "recipes.render", "checkpoint=zoo:lift-cube", "episodes=1", "max_steps=4",
                          "width=160", "height=120", f"out={tmp_path}"], cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (tmp_path / "lift_cube.gif").read_bytes()[:6] == b"GIF89a"


def test_tile_puts_clips_side_by_side_and_holds_the_shorter_ones_last_frame():
    """No OpenGL needed: frames are arrays. Two clips of 3 and 1 frames give 3 frames twice as wide;
    the short clip's panel holds its last frame; a label darkens its panel's top-left corner only."""
    from torchhand.render import tile

    a = [np.full((40, 30, 3), v, dtype=np.uint8) for v in (10, 20, 30)]
    b = [np.full((40, 30, 3), 200, dtype=np.uint8)]
    out = tile([a, b])
    assert len(out) == 3 and out[0].shape == (40, 60, 3)
    assert (out[2][:, :30] == 30).all() and (out[2][:, 30:] == 200).all()
    labelled = tile([a, b], ["lift", "explore"])
    corner = labelled[0][:5, 30:34]
    assert (corner == 0).all() and (labelled[0][25:, 30:] == 200).all()  # black box behind the text, rest untouched
    assert (labelled[0][:16, 3:30] > 128).any()  # light text in the first panel's box
    with pytest.raises(ValueError, match="different frame sizes"):
        tile([a, [np.zeros((10, 30, 3), dtype=np.uint8)]])
    with pytest.raises(ValueError, match="2 labels for 1 panels"):
        tile([a], ["x", "y"])


def test_render_several_zoo_policies_side_by_side(tmp_path, renderer):
    """The README's GIF command at a tiny size: one labelled panel per checkpoint, ``name`` and
    ``mp4=false`` honoured."""
    from PIL import Image

    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    out = subprocess.run([sys.executable, "-m", "recipes.render", "checkpoint=[zoo:lift-cube,zoo:explore-cube]", "episodes=1",
                          "max_steps=4", "width=160", "height=120", "gif_stride=1", f"out={tmp_path}", "name=pair", "mp4=false"],
                         cwd=ROOT, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, out.stderr[-2000:]
    assert [p.name for p in tmp_path.iterdir()] == ["pair.gif"]
    gif = Image.open(tmp_path / "pair.gif")
    assert gif.size == (320, 120) and gif.n_frames == 5
    assert "1 episodes x 2 policies" in out.stdout


def test_the_goal_is_drawn_beside_the_object_and_hidden_without_one():
    """Rotate's goal as a translucent copy of the object: two goals give two pictures; with no goal
    (lift, explore) the copy is not drawn at all, whatever orientation it was left at."""
    from torchhand.render import HandRenderer

    if not gl_library_present():
        pytest.skip("no OpenGL library: install libegl1 and libgl1-mesa-dri")
    env = make_env("rotate", "cube", seed=0)
    td = env.reset()
    r = HandRenderer(env, width=160, height=120)
    try:
        quarter = torch.tensor([0.7071, 0.0, 0.0, 0.7071])
        tilted = torch.tensor([0.7071, 0.7071, 0.0, 0.0])
        assert (r.frame(td["touch"], quarter) != r.frame(td["touch"], tilted)).any()
        assert (r.frame(td["touch"], quarter) != r.frame(td["touch"])).any()
        hidden = r.frame(td["touch"])
        r.frame(td["touch"], tilted)  # the copy moved, then hidden again
        assert (r.frame(td["touch"]) == hidden).all()
    finally:
        r.close()
