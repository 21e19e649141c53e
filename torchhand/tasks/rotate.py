"""Task 2, rotate (thesis Alg. 3.2, eq. 3.4): turn the object to goals about one axis."""

from __future__ import annotations

import math

import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded

from torchhand import keys
from torchhand.envs.model import N_SUBSTEPS, HandModel
from torchhand.geometry import quat_angle, quat_conj, quat_from_axis_angle, quat_mul, swing_angle, twist_angle
from torchhand.tasks import rewards
from torchhand.tasks.base import Task

AXES = ("z", "x")


class RotateTask(Task):
    """Rotate: reach goal orientations about ``axis``, each at least 30 degrees from the current one.

    A goal is the current orientation turned about the world ``axis`` by an angle whose magnitude
    is uniform in [``min_turn``, pi] (eq. 3.4: at least pi/6) and whose sign is random. On the way,
    the intermediate key orientations every ``key_spacing`` (30 degrees) along the shortest turn
    (Alg. 3.2's D2) pay +1 each, once; reaching the goal pays +20 and draws a new goal from the
    orientation reached. An orientation is "reached" within ``tolerance`` (rad, geodesic; default
    15 degrees, half the key spacing, so consecutive keys do not overlap). A drop pays -10 and ends
    the episode. The goal is observed as :data:`~torchhand.keys.GOAL_QUAT`.

    ``progress`` (not in the thesis; weight 0 by default, so the thesis's reward is unchanged) is a
    potential-based shaping term (Ng et al., 1999): the decrease of the geodesic angle to the goal
    over the step, in rad, ``angle(q_t, g) - angle(q_t+1, g)`` for the goal ``g`` held during the
    step. It sums to the angle closed per goal, so it adds a dense signal between the sparse keys
    without changing which policies are optimal (``task.options.weights.progress=10``: experiment 2's
    ``rotate_z_shaped`` run).

    Rates for rotation learning (not in the thesis; weight 0 by default), each from the object's
    orientation at consecutive control steps (a finite difference over the 40 ms step, not the
    simulator's angular velocity, which can spike at contact) and clipped to ``+-max_rate`` rad/s so
    that flinging the object does not pay (HORA clips its rotation reward the same way):

    - ``turn_rate``: the turn about ``axis`` toward the goal held during the step, rad/s (negative
      away from it);
    - ``spin``: the turn about ``axis`` in the direction ``spin_direction`` (+1 counter-clockwise),
      rad/s, with no goal: a one-way spinner reaches every goal in turn;
    - ``tilt``: the rotation off ``axis`` (the swing of the step's rotation), rad/s, >= 0: a
      penalty with a negative weight;
    - ``off_axis``: how far the object is off the goal's axis, rad, >= 0: the swing of the rotation
      still to do (``goal * conj(q)`` less its twist about ``axis``). Not a rate: the tilt a spinning
      policy accumulates since its goal was drawn, which no turn about ``axis`` removes and which
      keeps every later goal out of ``tolerance`` (geodesic) however far the object turns. A
      penalty with a negative weight, recomputed for a relabelled goal;
    - ``action_rate``: the squared change of the 20 actuator targets over the step: a penalty;
    - ``pose``: the squared distance (rad^2, summed over the 24 joints) of the hand's joint angles
      from those it started the episode with: a penalty (HORA's, which makes the hand break and
      re-make contacts rather than drift into a cramped grasp).

    ``max_turn`` (pi, the thesis, by default) bounds the goal's turn: a goal curriculum starts it
    small and widens it to pi while training (``task.train_options.schedule``, docs/tasks.md).
    ``max_turn``, ``tolerance`` and every weight are :attr:`schedulable`.

    ``goal_timeout`` (not in the thesis; ``None``, off, by default) ends an episode as *truncated*
    (not terminated: the value bootstraps, nothing was failed) when ``goal_timeout`` steps pass
    without a goal reached, as Dactyl's per-goal timeout and IsaacGym's ``resetTime`` do. It is a
    training setting: a hand that holds the object still stops filling the batch with 1000-step
    episodes of nothing, and the next start is fresh. ``recipes.train`` gives it to the training env
    only (``task.train_options``); evaluation keeps the thesis's 1000-step episodes.
    ``start_turn_axis`` (a base-env option, also training only; ``None`` by default) turns each
    training episode's start about a world axis by a uniform angle (``task.train_options.start_turn_axis=z``
    with ``axis=z``): the goals are drawn relative to the start, so this varies the headings the
    hand meets the object in, not the turns it is asked for.

    Terms: ``key_orientation`` (count), ``goal`` (0/1), ``drop``, ``progress`` (rad), ``turn_rate``,
    ``spin``, ``tilt`` (rad/s), ``off_axis`` (rad), ``action_rate``, ``pose`` (rad^2). Metric: :data:`~torchhand.keys.N_GOALS`.

    Examples:
        >>> from torchhand.envs import hand_model
        >>> task = RotateTask(hand_model("cube"), axis="x")
        >>> task.axis, task.n_keys
        ('x', 5)
    """

    name = "rotate"
    description = "turn the object to goal orientations about one axis (Alg. 3.2, eq. 3.4)"
    metric_key = keys.N_GOALS
    metric_name = "goals per episode"
    metric_label = "goals"
    has_goal = True
    thesis_cube = 0.23
    total_frames = 800_000  # Table 4.3
    default_weights = {"key_orientation": 1.0, "goal": 20.0, "drop": -10.0, "progress": 0.0,
                       "turn_rate": 0.0, "spin": 0.0, "tilt": 0.0, "off_axis": 0.0, "action_rate": 0.0, "pose": 0.0}
    schedulable = ("max_turn", "tolerance")
    train_only_options = ("goal_timeout", "start_turn_axis")
    #: the terms that depend on the goal and that :meth:`goal_terms` recomputes for another one
    #: (hindsight relabelling); ``key_orientation`` depends on the keys drawn with the goal too,
    #: which no later state tells, so relabelling needs its weight at 0
    relabel_terms = ("goal", "progress", "turn_rate", "off_axis")
    unrelabelled_terms = ("key_orientation",)
    env_defaults = {"randomize_orientation": False, "randomize_position": False, "max_steps": 1000, "start_turn_axis": None}

    def __init__(
        self,
        hand: HandModel,
        *,
        axis: str = "z",
        min_turn: float = math.pi / 6,
        max_turn: float = math.pi,
        key_spacing: float = math.pi / 6,
        tolerance: float = math.pi / 12,
        max_rate: float = 1.0,
        spin_direction: int = 1,
        goal_timeout: int | None = None,
        seed: int | None = None,
        **kwargs,
    ):
        super().__init__(hand, **kwargs)
        if axis not in AXES:
            raise ValueError(f"axis={axis!r}: unknown rotation axis {axis!r}; choose one of: {', '.join(map(repr, AXES))}")
        if not 0 < key_spacing <= math.pi:
            raise ValueError(f"key_spacing={key_spacing} rad must be in (0, pi]")
        _check_goal_range(min_turn, max_turn, tolerance)
        if not max_rate > 0:
            raise ValueError(f"max_rate={max_rate} rad/s must be > 0")
        if spin_direction not in (1, -1):
            raise ValueError(f"spin_direction={spin_direction}: +1 (counter-clockwise about the axis) or -1")
        if goal_timeout is not None and (isinstance(goal_timeout, bool) or not isinstance(goal_timeout, int) or goal_timeout < 1):
            raise ValueError(f"goal_timeout={goal_timeout!r}: a positive number of steps per goal, or None (no timeout, the thesis)")
        self.goal_timeout = goal_timeout
        self.axis, self.min_turn, self.key_spacing, self.tolerance = axis, float(min_turn), float(key_spacing), float(tolerance)
        self.max_turn = float(max_turn)
        self.max_rate, self.spin_direction = float(max_rate), int(spin_direction)
        self.dt = N_SUBSTEPS * float(hand.model.opt.timestep)  # one control step (s)
        self.n_keys = math.ceil(math.pi / key_spacing - 1e-9) - 1
        self.generator = torch.Generator()
        self.set_seed(0 if seed is None else seed)

    def set_seed(self, seed: int) -> None:
        """Seed the goal sampler (``HandEnv.set_seed`` calls this with a seed derived from the env's)."""
        self.generator.manual_seed(int(seed))

    def _new_goals(self, quat: torch.Tensor):
        """Goal [..., 4] and keys [..., K, 4] (with a validity mask) from orientations ``quat``."""
        batch = quat.shape[:-1]
        u = torch.rand((*batch, 2), generator=self.generator).to(quat.device)  # drawn on the CPU: the same goals on any device
        sign = torch.where(u[..., 1:] < 0.5, -1.0, 1.0)
        turn = sign * (self.min_turn + (self.max_turn - self.min_turn) * u[..., :1])  # [..., 1]
        goal = quat_mul(quat_from_axis_angle(self.axis, turn[..., 0]), quat)
        steps = torch.arange(1, self.n_keys + 1, dtype=quat.dtype, device=quat.device) * self.key_spacing
        key_angles = sign * steps  # [..., K]
        keys_q = quat_mul(quat_from_axis_angle(self.axis, key_angles), quat.unsqueeze(-2).expand(*batch, self.n_keys, 4))
        valid = steps < turn.abs() - 1e-6
        return goal, keys_q, valid

    def _reset_episode(self, tensordict_reset: TensorDictBase, mask: torch.Tensor) -> None:
        batch, state = tensordict_reset.batch_size, self.episode_state(tensordict_reset)
        quat = tensordict_reset.get(keys.OBJECT_POSE)[..., 3:]
        goal = state.ensure("goal", (*batch, 4), device=quat.device)
        key_q = state.ensure("keys", (*batch, self.n_keys, 4), device=quat.device)
        pending = state.ensure("pending", (*batch, self.n_keys), torch.bool, False, device=quat.device)
        count = state.ensure("count", (*batch, 1), torch.int64, 0, device=quat.device)
        since = state.ensure("since", (*batch, 1), torch.int64, 0, device=quat.device)
        joints = tensordict_reset.get(keys.JOINT_POS)
        start = state.ensure("start_joints", joints.shape, joints.dtype, 0, device=quat.device)
        new_goal, new_keys, valid = self._new_goals(quat)
        m = mask.unsqueeze(-1)
        state["goal"] = torch.where(m, new_goal, goal)
        state["keys"] = torch.where(m.unsqueeze(-1), new_keys, key_q)
        state["pending"] = torch.where(m, valid, pending)
        state["count"] = torch.where(m, torch.zeros_like(count), count)
        state["since"] = torch.where(m, torch.zeros_like(since), since)
        state["start_joints"] = torch.where(m, joints, start)
        tensordict_reset.set(keys.GOAL_QUAT, state["goal"].clone())

    def episode_state_spec(self, shape, device):
        """The goal and its keys (``pending``: the keys still to be paid), the goals reached
        (``count``), the steps since the last one (``since``, ``goal_timeout``'s clock) and the
        joints at the episode's start (the ``pose`` term's reference)."""
        flag = lambda *tail: Categorical(2, shape=(*shape, *tail), dtype=torch.bool, device=device)  # noqa: E731
        return {
            "goal": Unbounded(shape=(*shape, 4), device=device),
            "keys": Unbounded(shape=(*shape, self.n_keys, 4), device=device),
            "pending": flag(self.n_keys),
            "count": Unbounded(shape=(*shape, 1), dtype=torch.int64, device=device),
            "since": Unbounded(shape=(*shape, 1), dtype=torch.int64, device=device),
            "start_joints": Unbounded(shape=(*shape, self.hand.n_joints), device=device),
        }

    def _rates(self, before: torch.Tensor, after: torch.Tensor, goal: torch.Tensor, moved: torch.Tensor) -> dict:
        """The clipped rates (rad/s) of the step from orientation ``before`` to ``after``: about the
        axis toward ``goal`` and in the spin direction, and off the axis; 0 where ``moved``."""
        step = quat_mul(after, quat_conj(before))  # world-frame rotation over the step
        turn = twist_angle(step, self.axis)
        swing = (swing_angle(step, self.axis) / self.dt).unsqueeze(-1)
        toward = torch.sign(twist_angle(quat_mul(goal, quat_conj(before)), self.axis))
        rate = (turn / self.dt).unsqueeze(-1)
        out = {"turn_rate": (toward.unsqueeze(-1) * rate), "spin": self.spin_direction * rate, "tilt": swing}
        return {k: torch.where(moved, torch.zeros_like(v), v.clamp(-self.max_rate, self.max_rate)) for k, v in out.items()}

    def _terms(self, tensordict, next_tensordict, dropped):
        state = self.episode_state(next_tensordict)
        quat = next_tensordict.get(keys.OBJECT_POSE)[..., 3:]
        alive = ~dropped
        # "pending" marks the keys still to be paid; newly_reached wants the claimed ones.
        reached = rewards.newly_reached(quat, state["keys"], ~state["pending"], self.tolerance) & alive
        pending = state["pending"] & ~reached
        # no progress across a drop or a physics restart (the object was moved, not turned)
        moved = dropped | next_tensordict.get(keys.SIM_RESET, torch.zeros_like(dropped))
        before_quat = tensordict.get(keys.OBJECT_POSE)[..., 3:]
        rates = self._rates(before_quat, quat, state["goal"], moved)
        goal_terms = self.goal_terms(before_quat, quat, state["goal"], dropped=dropped, moved=moved, rates=rates)
        # the targets the physics received this step against the last step's (AppliedAction's)
        applied = tensordict.get(keys.ACTION)
        previous = tensordict.get(keys.APPLIED_ACTION, None)
        action_rate = (torch.zeros_like(goal_terms["progress"]) if previous is None or previous.shape != applied.shape
                       else (applied - previous).pow(2).sum(-1, keepdim=True))
        pose = (next_tensordict.get(keys.JOINT_POS) - state["start_joints"]).pow(2).sum(-1, keepdim=True)
        at_goal = goal_terms["goal"].bool()
        new_goal, new_keys, valid = self._new_goals(quat)
        state["goal"] = torch.where(at_goal, new_goal, state["goal"])
        state["keys"] = torch.where(at_goal.unsqueeze(-1), new_keys, state["keys"])
        state["pending"] = torch.where(at_goal, valid, pending)
        state["count"] = state["count"] + at_goal.to(torch.int64)
        # steps since the last goal (or the episode's start): goal_timeout's clock
        state["since"] = torch.where(at_goal, torch.zeros_like(state["since"]), state["since"] + 1)
        next_tensordict.set(keys.GOAL_QUAT, state["goal"].clone())
        return {
            "key_orientation": reached.sum(-1, keepdim=True).float(),
            "drop": dropped.float(),
            **rates,
            **goal_terms,
            "action_rate": action_rate,
            "pose": pose,
        }

    def goal_terms(self, before: torch.Tensor, after: torch.Tensor, goal: torch.Tensor, *, dropped: torch.Tensor,
                   moved: torch.Tensor, rates: dict | None = None) -> dict[str, torch.Tensor]:
        """The terms that depend on the goal (:attr:`relabel_terms`), for a step from orientation
        ``before`` to ``after`` [..., 4] under ``goal``: ``goal`` (reached within ``tolerance``, not
        on a drop), ``progress`` (the angle closed), ``turn_rate`` and ``off_axis`` (the swing of the
        rotation from ``after`` to ``goal``; 0 where ``moved``: the object was put, not tilted). A
        pure function of its inputs, so that hindsight relabelling (``algo.her``) recomputes them for
        another goal."""
        to_goal = quat_angle(after, goal).unsqueeze(-1)
        zero = torch.zeros_like(to_goal)
        progress = torch.where(moved, zero, quat_angle(before, goal).unsqueeze(-1) - to_goal)
        turn = (rates if rates is not None else self._rates(before, after, goal, moved))["turn_rate"]
        rest = quat_mul(goal, quat_conj(after))  # world-frame rotation still to do
        swing = swing_angle(rest, self.axis).unsqueeze(-1)
        return {"goal": ((to_goal < self.tolerance) & ~dropped).float(), "progress": progress, "turn_rate": turn,
                "off_axis": torch.where(moved, zero, swing)}

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict = super()._step(tensordict, next_tensordict)
        if self.goal_timeout is not None:
            timed_out = self.episode_state(next_tensordict)["since"] >= self.goal_timeout
            next_tensordict.set(keys.TRUNCATED, next_tensordict.get(keys.TRUNCATED) | timed_out)
            next_tensordict.set(keys.DONE, next_tensordict.get(keys.DONE) | timed_out)
        return next_tensordict

    def _metric(self, tensordict):
        return self.episode_state(tensordict).get("count")

    def _set_scheduled(self, name: str, value: float) -> None:
        _check_goal_range(self.min_turn, value if name == "max_turn" else self.max_turn,
                          value if name == "tolerance" else self.tolerance, prefix=f"schedule: {name}={value}: ")
        setattr(self, name, value)

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        observation_spec = super().transform_observation_spec(observation_spec)
        shape = observation_spec.shape
        observation_spec[keys.GOAL_QUAT] = Unbounded(shape=(*shape, 4), device=observation_spec.device)
        return observation_spec


def _check_goal_range(min_turn: float, max_turn: float, tolerance: float, prefix: str = "") -> None:
    if not 0 < min_turn <= math.pi:
        raise ValueError(f"{prefix}min_turn={min_turn} rad must be in (0, pi]")
    if not min_turn <= max_turn <= math.pi + 1e-9:
        raise ValueError(f"{prefix}max_turn={max_turn} rad must be in [min_turn, pi] = [{min_turn:.4g}, {math.pi:.4g}]")
    if not 0 < tolerance < min_turn:
        raise ValueError(f"{prefix}tolerance={tolerance} rad must be in (0, min_turn): a new goal must not be reached at once")
