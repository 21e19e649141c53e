"""The ``"native"`` backend: N Shadow Hands stepped together in MuJoCo's batched C rollout.

Same assets, keys, specs, options and reset as the ``"gym"`` backend, without gymnasium-robotics'
per-joint Python observation code: the model is loaded once, the observation addresses come from
:class:`~torchhand.envs.HandModel`, all N hands step in one ``mujoco.rollout`` call (the GIL
released; on a persistent thread pool where the env has more than one thread, on the calling thread
where it has one), and observations and resets are numpy array operations over the batch.
Hand-written because no library steps a batch of MuJoCo models behind TorchRL's ``EnvBase``.

Parity with the gym backend is exact: the same control (range centre + action x half range,
clipped) is held for the same 20 substeps of 2 ms from the same state, and both start each env
step's constraint solve from a zero warm start (stock gymnasium-robotics carries it over: see
``gym_backend._ThesisReset._mujoco_step``). ``tests/test_native_backend.py`` pins it.
"""

from __future__ import annotations

import ctypes
import os
import weakref

import mujoco
import numpy as np
import torch
from mujoco import rollout
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from torchhand import keys
from torchhand.envs.constants import TOUCH_MODES
from torchhand.envs.model import (
    MAX_SPEED,
    N_SETTLE_STEPS,
    N_SUBSTEPS,
    RESET_MIN_HEIGHT,
    check_finite_action,
    hand_model,
)
from torchhand.envs.reset import ResetOptions, sample_starts
from torchhand.envs.specs import set_hand_specs

STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
MAX_RESET_TRIES = 100

# The envs that hold a MuJoCo thread pool, for the fork handler below.
_POOL_HOLDERS: weakref.WeakSet = weakref.WeakSet()


def _disown_pools_after_fork() -> None:
    """In a forked child: give up the thread pools inherited from the parent, never freeing them.

    A fork copies a pool's C++ object but none of its threads. Freeing that copy (when the child's
    garbage collector reaches an env the parent had dropped, e.g. in TorchRL's worker, which runs
    ``gc.collect()`` when it closes) blocks for ever: the destructor waits on the condition
    variable of threads that do not exist in this process (``pthread_cond_destroy``). So each
    inherited pool is kept alive with one reference that is never given back (a leak of a few
    bytes per pool, in the child only), and an env that steps again in the child starts its own.
    """
    for env in list(_POOL_HOLDERS):
        pool, env._pool = env._pool, None
        if pool is not None:
            ctypes.pythonapi.Py_IncRef(ctypes.py_object(pool))


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_disown_pools_after_fork)


def unstable(states: np.ndarray, sensordata: np.ndarray, qvel: slice, *, started_at: np.ndarray, dt: float) -> np.ndarray:
    """Per row: NaN/Inf in the physics state or the sensors, a runaway speed, or a step that MuJoCo
    itself cut short: on NaN/Inf/huge accelerations it warns ("the simulation is unstable") and
    resets the data, which sets its clock back to 0, so the step ends before ``started_at + dt``."""
    finite = np.isfinite(states).all(-1) & np.isfinite(sensordata).all(-1)
    with np.errstate(invalid="ignore"):
        runaway = np.abs(states[:, qvel]).max(-1) > MAX_SPEED
        cut_short = states[:, 0] < started_at + 0.5 * dt
    return ~finite | runaway | cut_short


class NativeHandEnv(EnvBase):
    """A batch of ``num_envs`` hands, each with its own physics state, stepped in one rollout call.

    Args:
        object: ``"cube"``, ``"egg"`` or ``"pen"``.
        num_envs: hands in the batch (the env's ``batch_size`` is ``[num_envs]``); ``None`` is one
            hand with ``batch_size=[]``, like the gym backend.
        num_threads: rollout threads (default: ``min(num_envs, os.cpu_count())``).
        touch: touch mode, as for the gym backend.
        reset_options: see :class:`~torchhand.envs.ResetOptions`.
        device: torch device of the tensors.
    """

    def __init__(
        self,
        object: str,
        *,
        num_envs: int | None = None,
        num_threads: int | None = None,
        touch: str = "continuous",
        reset_options: ResetOptions = ResetOptions(),  # noqa: B008 - frozen: one shared default is safe
        device="cpu",
        touch_threshold: float = 0.0,
    ):
        if num_envs is not None and (not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1):
            raise ValueError(f"num_envs={num_envs!r} must be a positive integer (or None for one unbatched hand)")
        super().__init__(batch_size=torch.Size([] if num_envs is None else [num_envs]), device=device)
        num_envs = 1 if num_envs is None else num_envs
        self.hand = hand = hand_model(object)
        self.touch_mode, self.touch_threshold = touch, float(touch_threshold)
        self.reset_options = reset_options
        self.num_envs = num_envs
        self.num_threads = num_threads or max(1, min(num_envs, os.cpu_count() or 1))
        if self.num_threads < 1:
            raise ValueError(f"num_threads={num_threads!r} must be >= 1")
        model = hand.model
        self._pool: rollout.Rollout | None = None  # started at the first step (_rollout)
        self._datas = [mujoco.MjData(model) for _ in range(self.num_threads)]
        template = mujoco.MjData(model)
        mujoco.mj_forward(model, template)
        self._init_qpos = template.qpos.copy()  # what gymnasium-robotics' reset starts from
        self._state_size = mujoco.mj_stateSize(model, STATE_SPEC)
        self._template = np.empty(self._state_size)
        mujoco.mj_getState(model, template, self._template, STATE_SPEC)
        self._qpos = slice(1, 1 + model.nq)
        self._qvel = slice(1 + model.nq, 1 + model.nq + model.nv)
        self.state = np.tile(self._template, (num_envs, 1))
        self.sensordata = np.zeros((num_envs, model.nsensordata))
        self.rest_ctrl = np.tile(hand.ctrl_center, (num_envs, 1))
        self.rng = np.random.default_rng()
        self.sim_resets = 0  # hands restarted after an unstable step, since construction
        set_hand_specs(self, self.hand)

    # --- observations ---------------------------------------------------------------------------
    def _touch(self, sensordata: np.ndarray) -> np.ndarray:
        raw = sensordata[:, self.hand.touch_adr]
        mode = TOUCH_MODES[self.touch_mode][1]
        if mode == "boolean":
            return (raw > self.touch_threshold).astype(np.float64)
        if mode == "log":
            return np.log(raw + 1.0)
        return raw

    def _observation(self) -> dict:
        h = self.hand
        qpos, qvel = self.state[:, self._qpos], self.state[:, self._qvel]
        joint_pos = qpos[:, h.hand_qpos_adr]
        obs = {
            keys.TOUCH: self._touch(self.sensordata),
            keys.OBJECT_POSE: qpos[:, h.object_qpos_adr],
            keys.OBJECT_VEL: qvel[:, h.object_dof_adr],
            keys.JOINT_POS: joint_pos,
            keys.JOINT_VEL: qvel[:, h.hand_dof_adr],
            keys.ACTUATOR_POS: h.to_action_units(joint_pos[:, h.actuator_joint]),
            keys.REST_CTRL: h.to_action_units(self.rest_ctrl),
        }
        return {k: torch.as_tensor(v, dtype=torch.float32, device=self.device).reshape(*self.batch_size, -1) for k, v in obs.items()}

    def _flags(self, td: dict) -> dict:
        for key in (keys.DONE, keys.TERMINATED, keys.TRUNCATED):
            td[key] = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return td

    # --- physics --------------------------------------------------------------------------------
    @property
    def _rollout(self) -> rollout.Rollout:
        """The rollout runner: a persistent pool of ``num_threads`` threads, or none for one thread.

        One thread runs on the calling thread (``nthread=0``): a pool of one would only make the
        caller wait for it, and a thread that outlives the env is what a process forked from this
        one inherits without its thread (see ``_disown_pools_after_fork``). A TorchRL env sits in
        reference cycles, so one dropped without ``close`` lives on until the garbage collector
        reaches it, and TorchRL's ``EnvCreator`` drops a copy in every process that builds a
        ``ParallelEnv`` of these envs: ``close`` stops the pool at once.
        """
        if self._pool is None:
            self._pool = rollout.Rollout(nthread=0 if self.num_threads == 1 else self.num_threads)
            if self.num_threads > 1:
                _POOL_HOLDERS.add(self)
        return self._pool

    def close(self, *, raise_if_closed: bool = True) -> None:
        # Stop the pool's threads now rather than whenever the garbage collector frees the env
        # (see _rollout); an env stepped again after close starts a new pool.
        pool, self._pool = getattr(self, "_pool", None), None  # None too if __init__ failed before it
        _POOL_HOLDERS.discard(self)
        if pool is not None:
            pool.close()
        super().close(raise_if_closed=raise_if_closed)

    def _simulate(self, states: np.ndarray, ctrl: np.ndarray, nstep: int) -> tuple[np.ndarray, np.ndarray]:
        """Hold ``ctrl`` [K, nu] (rad) for ``nstep`` substeps from ``states`` [K, S], all K at once."""
        control = np.repeat(ctrl[:, None, :], nstep, axis=1)
        state, sensordata = self._rollout.rollout(
            self.hand.model, self._datas, states, control, nstep=nstep, skip_checks=False
        )
        return state[:, -1], sensordata[:, -1]

    def _sensors(self, states: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """Sensor readings of ``states`` themselves (what ``mj_forward`` computes), for all at once:
        a one-substep rollout computes them before it integrates; the stepped state is dropped."""
        control = ctrl[:, None, :]
        _, sensordata = self._rollout.rollout(self.hand.model, self._datas, states, control, nstep=1)
        return sensordata[:, 0]

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION).detach().cpu().numpy().astype(np.float64).reshape(self.num_envs, -1)
        check_finite_action(action, keys.ACTION)
        h = self.hand
        ctrl = np.clip(h.ctrl_center + np.clip(action, -1.0, 1.0) * h.ctrl_half_range, h.ctrl_low, h.ctrl_high)
        started_at = self.state[:, 0].copy()
        self.state, self.sensordata = self._simulate(self.state, ctrl, N_SUBSTEPS)
        # An unstable simulation (NaN/Inf, runaway speeds) restarts that hand from a fresh episode
        # start; the step reports it (sim_reset) and ends the episode as truncated, not failed.
        bad = unstable(self.state, self.sensordata, self._qvel, started_at=started_at, dt=N_SUBSTEPS * h.model.opt.timestep)
        if bad.any():
            self._restart(np.flatnonzero(bad))
            self.sim_resets += int(bad.sum())
        out = self._flags(self._observation())
        out[keys.REWARD] = torch.zeros((*self.batch_size, 1), dtype=torch.float32, device=self.device)
        flag = torch.as_tensor(bad, device=self.device).reshape(*self.batch_size, 1)
        out[keys.SIM_RESET] = flag
        out[keys.TRUNCATED] = flag.clone()
        out[keys.DONE] = flag.clone()
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _start_states(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """``k`` episode starts as full physics states, and their rest controls (rad)."""
        qpos, ctrl = sample_starts(self.hand, self._init_qpos, self.reset_options, self.rng, k)
        states = np.tile(self._template, (k, 1))
        states[:, 0] = 0.0
        states[:, self._qpos] = qpos
        states[:, self._qvel] = 0.0
        return states, ctrl

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        idx = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask.reshape(self.num_envs, -1).any(-1).cpu().numpy())
        self._restart(idx)
        out = self._flags(self._observation())
        out[keys.SIM_RESET] = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _restart(self, idx: np.ndarray) -> None:
        """New episode starts for the hands ``idx``: sampled, settled, retried until on the palm."""
        pending = idx
        for _ in range(MAX_RESET_TRIES):
            if pending.size == 0:
                break
            starts, ctrl = self._start_states(pending.size)
            settled, _ = self._simulate(starts, ctrl, N_SETTLE_STEPS * N_SUBSTEPS)
            sensordata = self._sensors(settled, ctrl)
            z = settled[:, self._qpos][:, self.hand.object_qpos_adr[2]]
            ok = (z > RESET_MIN_HEIGHT) & np.isfinite(settled).all(-1)
            done_idx = pending[ok]
            self.state[done_idx] = settled[ok]
            self.sensordata[done_idx] = sensordata[ok]
            self.rest_ctrl[done_idx] = ctrl[ok]
            pending = pending[~ok]  # drawn again, as gymnasium-robotics retries a failed reset
        else:
            raise RuntimeError(f"could not start an episode with the object on the palm in {MAX_RESET_TRIES} tries")

    def _set_seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)

    # --- for tests and tools ------------------------------------------------------------------
    def to_mjdata(self, index: int, data: mujoco.MjData) -> mujoco.MjData:
        """Put the physics state of env ``index`` into ``data`` (e.g. for rendering), forward-computed."""
        mujoco.mj_setState(self.hand.model, data, self.state[index], STATE_SPEC)
        mujoco.mj_forward(self.hand.model, data)
        return data

    def load_mjdata(self, index: int, data: mujoco.MjData, rest_ctrl: np.ndarray | None = None) -> None:
        """Put env ``index`` in the physics state of ``data`` (for example a gymnasium-robotics env's)."""
        mujoco.mj_getState(self.hand.model, data, self.state[index], STATE_SPEC)
        self.sensordata[index] = data.sensordata
        if rest_ctrl is not None:
            self.rest_ctrl[index] = rest_ctrl
