"""Videos of the hand acting: ``python -m recipes.render checkpoint=PATH object=egg episodes=3``
(installed: ``torchhand-render``).

Writes an MP4 and a GIF (touch sensors lit red on contact) with MuJoCo's offscreen renderer; no
display or GPU needed (``MUJOCO_GL=egl``, the default here, or ``osmesa``; see torchhand/render.py).
"""

from torchhand.cli import hydra_entry, run_render
from torchhand.conf import CONF_DIR

main = hydra_entry(run_render, str(CONF_DIR / "render"), "render", "render")

if __name__ == "__main__":
    main()
