import os

import pytest
import torch

os.environ.setdefault("MUJOCO_GL", "egl")

from torchhand.envs.constants import OBJECTS, TOUCH_MODES  # noqa: E402
from torchhand.synergies import SYNERGIES  # noqa: E402
from torchhand.tasks import TASKS  # noqa: E402

ALL_OBJECTS = sorted(OBJECTS)
ALL_TASKS = sorted(TASKS)
ALL_SYNERGIES = list(SYNERGIES)
ALL_TOUCH = sorted(TOUCH_MODES)


@pytest.fixture(autouse=True)
def _few_threads():
    torch.set_num_threads(1)
    yield
