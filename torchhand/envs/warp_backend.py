"""The ``"warp"`` backend: N Shadow Hands as N worlds of one MuJoCo Warp batch, on a GPU or Warp's CPU.

The same assets, keys, specs, options, reset distribution, settle and touch layout as the
``"native"`` backend (:class:`~torchhand.envs.native_backend.NativeHandEnv`), with the batch held
on the torch device: MuJoCo Warp (``mujoco_warp``) keeps every hand's physics state in Warp
arrays, and the env reads and writes them through zero-copy torch views (``warp.to_torch``), so on
``device="cuda"`` an env step is torch ops and Warp kernels on the GPU with no copy through the
host. Install it with ``pip install torchhand[warp]``.

How it mirrors the native backend:

- **Control:** the same ``ctrl = clip(centre + clip(action) * half range)`` (in float64, then
  stored in Warp's float32), held for the same ``N_SUBSTEPS`` substeps of 2 ms.
- **Warm start:** each env step starts its constraint solve from a zero warm start
  (``qacc_warmstart`` zeroed for every world), as the native backend's rollout call does and as
  torchhand's gym backend does; within the step it carries over from substep to substep.
- **Sensors:** after the step, ``sensordata`` is what MuJoCo's last ``mj_step`` computed (the
  sensors of the state before the last substep), as in gymnasium-robotics and the native backend;
  after a reset, those of the settled state itself (a ``forward`` from a zero warm start).
- **Reset:** starts are drawn by :func:`~torchhand.envs.reset.sample_starts` from the env's
  numpy generator and settled for ``N_SETTLE_STEPS`` env steps with the rest control held; a start
  whose object fell off the palm (or went non-finite) is drawn again. A Warp batch steps all its
  worlds at once, so starts are settled in a second Warp batch of ``num_envs`` worlds, a whole
  batch at a time, and kept in a first-in-first-out pool: a partial reset of one hand takes the
  pool's next settled start (settling a new batch only when the pool is empty), and the other
  hands' state is not touched (the second batch doubles MuJoCo Warp's per-world memory). A full
  reset after ``set_seed`` draws exactly what the native backend draws for the same seed
  (``num_envs`` starts in one call) when every start settles on the palm; later partial resets
  draw the same distribution in another order. ``set_seed`` empties the pool.
- **Graphs:** the 20 substeps of an env step are captured once per Warp batch as a Warp graph (a
  CUDA graph on a GPU) and replayed: each step, and 10 times for the settle.
- **Instability:** a hand whose state or sensors went non-finite, whose speed ran away, or whose
  world MuJoCo Warp flagged ``BADQACC`` is restarted from a fresh start and the step reports it
  (``sim_reset``, truncated), as on the native backend. Contact or constraint buffer overflows
  (more contacts than ``nconmax`` or rows than ``njmax`` per world) are logged once: raise them.

Parity: MuJoCo Warp computes in float32 with its own collision and solver kernels, so it is not
bit-identical to MuJoCo C's float64: ``tests/test_warp_backend.py`` states the tolerance.
"""

from __future__ import annotations

import logging
import os
import time

import mujoco
import numpy as np
import torch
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
from torchhand.envs.native_backend import MAX_RESET_TRIES
from torchhand.envs.reset import ResetOptions, sample_starts
from torchhand.envs.specs import set_hand_specs
from torchhand.errors import UserError

LOGGER = logging.getLogger("torchhand.warp")

#: where Warp keeps its compiled kernels when set (else Warp's own default: $WARP_CACHE_PATH, or
#: ~/.cache/warp/<warp version>); read before Warp initializes
CACHE_ENV = "TORCHHAND_WARP_CACHE"

#: contacts and constraint rows allocated per world. MuJoCo C's largest counts under random control
#: (3 x 100-step episodes per object): 11 contacts and 87 rows (cube); MuJoCo Warp's defaults for
#: this model (192 contacts, 64 rows) would drop rows on the cube.
NCONMAX = 64
NJMAX = 192

INSTALL_HINT = "pip install torchhand[warp]"


class WarpUnavailable(UserError, ImportError):
    """``backend="warp"`` without MuJoCo Warp installed (or without the device it was asked for).

    A :class:`~torchhand.errors.UserError` (the commands print one line and exit 2) and an
    ``ImportError`` (``except ImportError`` catches it); the message names the fix."""


def import_warp():
    """``(warp, mujoco_warp)``, imported, with the kernel cache set from ``$TORCHHAND_WARP_CACHE``.

    Raises:
        WarpUnavailable: MuJoCo Warp (or Warp) is not installed; the message says
            ``pip install torchhand[warp]``.
    """
    try:
        import mujoco_warp as mjw
        import warp as wp
    except ImportError as err:
        raise WarpUnavailable(
            f"backend='warp' needs MuJoCo Warp, which is not importable here ({err}); install it with "
            f"`{INSTALL_HINT}` (mujoco-warp and warp-lang), or use backend='native'"
        ) from err
    cache = os.environ.get(CACHE_ENV)
    if cache:
        cache = os.path.expanduser(cache)
        from warp._src import context  # whether Warp has initialized: no public flag

        if getattr(context, "runtime", None) is None:
            wp.config.kernel_cache_dir = cache
        elif os.path.realpath(str(wp.config.kernel_cache_dir)) != os.path.realpath(cache):
            LOGGER.warning("%s=%s ignored: Warp was initialized before torchhand, with its kernel cache in %s",
                           CACHE_ENV, cache, wp.config.kernel_cache_dir)
    return wp, mjw


def warp_device(wp, device: torch.device):
    """The Warp device of a torch device (``cpu`` or ``cuda[:i]``), or a :class:`WarpUnavailable`."""
    if device.type == "cpu":
        return wp.get_device("cpu")
    if device.type == "cuda":
        if not wp.is_cuda_available():
            raise WarpUnavailable(
                f"device={str(device)!r}: Warp finds no CUDA device here (no NVIDIA driver or GPU); "
                f"use device='cpu' (Warp's CPU device: for tests, slow) or backend='native'"
            )
        return wp.get_device(f"cuda:{device.index if device.index is not None else torch.cuda.current_device()}")
    raise UserError(f"device={str(device)!r}: the warp backend runs on 'cpu' or 'cuda'")


class WarpHandEnv(EnvBase):
    """A batch of ``num_envs`` hands, each one world of a MuJoCo Warp batch, on the torch ``device``.

    Args:
        object: ``"cube"``, ``"egg"`` or ``"pen"``.
        num_envs: hands in the batch (``batch_size=[num_envs]``); ``None`` is one hand with
            ``batch_size=[]``.
        touch: touch mode, as for the other backends.
        reset_options: see :class:`~torchhand.envs.ResetOptions`.
        device: ``"cuda"`` (the point of this backend) or ``"cpu"`` (Warp's CPU device: correct,
            slow, for tests and machines without a GPU).
        nconmax, njmax: contacts and constraint rows allocated per world (:data:`NCONMAX`,
            :data:`NJMAX`).
        graph: replay each env step (and the reset settle) as a Warp graph captured at its first
            call (a CUDA graph on a GPU) rather than launching MuJoCo Warp's kernels one by one from
            Python: the same results, ~10x faster on Warp's CPU device, where launches dominate
            (default: on).
        deterministic: MuJoCo Warp's deterministic mode (stable contact order, invariant atomic
            sums): on a GPU, the same seed and actions then give the same trajectory run to run, at
            a cost in speed. Warp's CPU device runs kernels in order and is deterministic anyway.
    """

    def __init__(
        self,
        object: str,
        *,
        num_envs: int | None = None,
        touch: str = "continuous",
        reset_options: ResetOptions = ResetOptions(),  # noqa: B008 - frozen: one shared default is safe
        device="cpu",
        nconmax: int = NCONMAX,
        njmax: int = NJMAX,
        graph: bool | None = None,
        deterministic: bool = False,
        touch_threshold: float = 0.0,
    ):
        if num_envs is not None and (not isinstance(num_envs, int) or isinstance(num_envs, bool) or num_envs < 1):
            raise ValueError(f"num_envs={num_envs!r} must be a positive integer (or None for one unbatched hand)")
        wp, mjw = import_warp()
        wp_device = warp_device(wp, torch.device(device))  # before EnvBase touches a device that may not exist
        super().__init__(batch_size=torch.Size([] if num_envs is None else [num_envs]), device=device)
        self._wp, self._mjw = wp, mjw
        self._wp_device = wp_device
        num_envs = 1 if num_envs is None else num_envs
        self.hand = hand = hand_model(object)
        self.touch_mode, self.touch_threshold = touch, float(touch_threshold)
        self.reset_options = reset_options
        self.num_envs = num_envs
        self.use_graph = True if graph is None else bool(graph)
        mjm = hand.model
        template = mujoco.MjData(mjm)
        mujoco.mj_forward(mjm, template)
        self._init_qpos = template.qpos.copy()  # what gymnasium-robotics' reset starts from
        with wp.ScopedDevice(self._wp_device):
            self._model = mjw.put_model(mjm)
            # torchhand reads MuJoCo Warp's per-world overflow flags itself (_check_overflow): no printf
            self._model.opt.warn_overflow = 0
            if deterministic:
                self._model.opt.deterministic = int(mjw.DeterminismType.ALL)
            self._data = mjw.make_data(mjm, nworld=num_envs, nconmax=nconmax, njmax=njmax)
            self._pool_data = mjw.make_data(mjm, nworld=num_envs, nconmax=nconmax, njmax=njmax)
        self._views = {id(d): self._torch_views(d) for d in (self._data, self._pool_data)}
        self._graphs: dict = {}
        self._tensors = self._views[id(self._data)]
        dev, f64 = self.device, torch.float64
        self._ctrl_center = torch.as_tensor(hand.ctrl_center, dtype=f64, device=dev)
        self._ctrl_half = torch.as_tensor(hand.ctrl_half_range, dtype=f64, device=dev)
        self._ctrl_low = torch.as_tensor(hand.ctrl_low, dtype=f64, device=dev)
        self._ctrl_high = torch.as_tensor(hand.ctrl_high, dtype=f64, device=dev)
        index = lambda a: torch.as_tensor(np.asarray(a), dtype=torch.long, device=dev)  # noqa: E731
        self._touch_adr = index(hand.touch_adr)
        self._hand_qpos_adr, self._hand_dof_adr = index(hand.hand_qpos_adr), index(hand.hand_dof_adr)
        self._object_qpos_adr, self._object_dof_adr = index(hand.object_qpos_adr), index(hand.object_dof_adr)
        self._actuator_joint = index(hand.actuator_joint)
        self._object_z = int(hand.object_qpos_adr[2])
        self.rest_ctrl = self._ctrl_center.expand(num_envs, -1).clone()
        self.rng = np.random.default_rng()
        self._pool: dict[str, torch.Tensor] | None = None
        self.sim_resets = 0  # hands restarted after an unstable step, since construction
        self.overflows = 0  # env steps in which some world overflowed its contact or row buffers
        self.compile_seconds: float | None = None  # the first physics call's time (kernel compile or cache load)
        set_hand_specs(self, self.hand)

    def _torch_views(self, d) -> dict[str, torch.Tensor]:
        """Zero-copy torch views of the Warp arrays the env reads and writes."""
        wp = self._wp
        views = {name: wp.to_torch(getattr(d, name)) for name in ("time", "qpos", "qvel", "ctrl", "qacc_warmstart", "sensordata", "overflow")}
        if self.hand.model.na:
            views["act"] = wp.to_torch(d.act)
        return views

    # --- observations ---------------------------------------------------------------------------
    def _to_action_units(self, angles: torch.Tensor) -> torch.Tensor:
        return (angles.to(torch.float64) - self._ctrl_center) / self._ctrl_half

    def _touch(self, sensordata: torch.Tensor) -> torch.Tensor:
        raw = sensordata[:, self._touch_adr]
        mode = TOUCH_MODES[self.touch_mode][1]
        if mode == "boolean":
            return (raw > self.touch_threshold).to(torch.float32)
        if mode == "log":
            return torch.log(raw.to(torch.float64) + 1.0)
        return raw

    def _observation(self) -> dict:
        t = self._tensors
        qpos, qvel = t["qpos"], t["qvel"]
        joint_pos = qpos[:, self._hand_qpos_adr]
        obs = {
            keys.TOUCH: self._touch(t["sensordata"]),
            keys.OBJECT_POSE: qpos[:, self._object_qpos_adr],
            keys.OBJECT_VEL: qvel[:, self._object_dof_adr],
            keys.JOINT_POS: joint_pos,
            keys.JOINT_VEL: qvel[:, self._hand_dof_adr],
            keys.ACTUATOR_POS: self._to_action_units(joint_pos[:, self._actuator_joint]),
            keys.REST_CTRL: self._to_action_units(self.rest_ctrl),
        }
        # advanced indexing copies: the observations do not alias Warp's arrays, which the next step overwrites
        return {k: v.to(torch.float32).reshape(*self.batch_size, -1) for k, v in obs.items()}

    def _flags(self, td: dict) -> dict:
        for key in (keys.DONE, keys.TERMINATED, keys.TRUNCATED):
            td[key] = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return td

    # --- physics --------------------------------------------------------------------------------
    def _launch(self, name: str, d, fn, *, repeat: int = 1, before=None, graph: bool = True) -> None:
        """Run ``before()`` once, then ``fn`` (MuJoCo Warp calls on ``d``) ``repeat`` times, on the
        env's Warp device, ordered after the torch work that wrote their inputs and before the torch
        work that reads their outputs. ``fn`` is replayed as a graph captured at its first call
        (``use_graph`` and ``graph``): the arrays it reads and writes stay the same. Capturing costs
        about as much as running (on Warp's CPU device ~0.4 s for 20 substeps), so only the 20
        substeps of one env step are captured, once per Warp batch; the settle replays them."""
        wp = self._wp
        first = self.compile_seconds is None
        started = time.perf_counter()
        cuda = self._wp_device.is_cuda
        with wp.ScopedDevice(self._wp_device):
            # Warp's CPU device runs each launch to completion before it returns; on CUDA Warp's
            # stream waits for torch's, and torch's for Warp's after (no host synchronization)
            warp_stream = wp.get_stream(self._wp_device) if cuda else None
            if cuda:
                torch_stream = wp.stream_from_torch(torch.cuda.current_stream(self.device))
                warp_stream.wait_stream(torch_stream)
            if before is not None:
                before()
            key, use_graph = (name, id(d)), graph and self.use_graph
            if use_graph and key not in self._graphs:
                try:
                    with wp.ScopedCapture(stream=warp_stream) as capture:
                        fn()  # recorded, not run
                    self._graphs[key] = capture.graph
                except Exception as err:  # a driver or Warp that cannot capture: run eagerly
                    LOGGER.warning("graph capture of MuJoCo Warp's %s failed (%s); launching its kernels one by one", name, err)
                    self.use_graph = use_graph = False
            for _ in range(repeat):
                if use_graph:
                    wp.capture_launch(self._graphs[key], stream=warp_stream)
                else:
                    fn()
            if cuda:
                torch_stream.wait_stream(warp_stream)
        if first:
            if cuda:
                wp.synchronize_device(self._wp_device)
            self.compile_seconds = time.perf_counter() - started
            LOGGER.info("MuJoCo Warp's first %s on %s took %.1f s (kernel compile or cache load)", name, self._wp_device, self.compile_seconds)

    def _substeps(self, d, nstep: int) -> None:
        """``nstep`` (a multiple of ``N_SUBSTEPS``) substeps of every world of ``d`` with its ``ctrl``
        held, from a zero warm start (carried over from substep to substep within)."""
        mjw, model = self._mjw, self._model
        if nstep % N_SUBSTEPS:
            raise ValueError(f"nstep={nstep}: a whole number of env steps ({N_SUBSTEPS} substeps) is replayed")

        def env_step():
            for _ in range(N_SUBSTEPS):
                mjw.step(model, d)

        self._launch("env step", d, env_step, repeat=nstep // N_SUBSTEPS, before=d.qacc_warmstart.zero_)

    def _forward(self, d) -> None:
        """``mj_forward`` of every world of ``d`` (its sensors) from a zero warm start."""
        self._launch("forward", d, lambda: self._mjw.forward(self._model, d), before=d.qacc_warmstart.zero_, graph=False)

    def _reset_worlds(self, d, mask: torch.Tensor | None) -> None:
        """MuJoCo Warp's ``reset_data`` of the worlds ``mask`` [nworld] bool selects (all for ``None``)."""
        wp, mjw = self._wp, self._mjw
        with wp.ScopedDevice(self._wp_device):
            if self._wp_device.is_cuda:
                torch.cuda.current_stream(self.device).synchronize()
            mjw.reset_data(self._model, d, None if mask is None else wp.from_torch(mask.contiguous(), dtype=wp.bool))
            if self._wp_device.is_cuda:
                wp.synchronize_device(self._wp_device)

    def _unstable(self, t: dict, started_at: torch.Tensor | None = None) -> torch.Tensor:
        """Per world: NaN/Inf in the state or the sensors, a runaway speed, MuJoCo Warp's BADQACC flag,
        or (given the clock at the step's start) a step cut short: the native backend's check, kept
        although MuJoCo Warp, unlike MuJoCo C, does not reset an unstable world itself."""
        state = torch.cat([t["qpos"], t["qvel"]], dim=-1)
        finite = torch.isfinite(state).all(-1) & torch.isfinite(t["sensordata"]).all(-1)
        runaway = t["qvel"].abs().amax(-1) > MAX_SPEED
        bad = ~finite | runaway | ((t["overflow"] & int(self._mjw.OverflowType.BADQACC)) != 0)
        if started_at is not None:
            bad |= t["time"].to(torch.float64) < started_at + 0.5 * N_SUBSTEPS * self.hand.model.opt.timestep
        return bad

    def _check_overflow(self, t: dict) -> None:
        """Log (the first time, then every 1000th) steps where a world ran out of contact or row slots."""
        mjw = self._mjw
        harmless = int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS | mjw.OverflowType.BADQACC)
        flags = t["overflow"] & ~harmless
        if bool((flags != 0).any()):
            self.overflows += 1
            if self.overflows == 1 or self.overflows % 1000 == 0:
                worlds = torch.nonzero(flags).flatten().tolist()[:16]
                LOGGER.warning(
                    "MuJoCo Warp ran out of contact or constraint slots (overflow flags %s) in hand(s) %s (%d steps so far): "
                    "its physics drop contacts there; build the env with larger nconmax/njmax (now %d/%d per world)",
                    sorted({int(f) for f in flags[flags != 0].tolist()}), worlds, self.overflows, self._data.naconmax // self.num_envs,
                    self._data.njmax,
                )
        t["overflow"].zero_()

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(keys.ACTION).detach().to(self.device, torch.float64).reshape(self.num_envs, -1)
        if not bool(torch.isfinite(action).all()):
            check_finite_action(action.cpu().numpy(), keys.ACTION)  # raises, naming the hands
        t = self._tensors
        ctrl = torch.minimum(torch.maximum(self._ctrl_center + action.clamp(-1.0, 1.0) * self._ctrl_half, self._ctrl_low), self._ctrl_high)
        t["ctrl"].copy_(ctrl)
        started_at = t["time"].to(torch.float64)
        t["overflow"].zero_()
        self._substeps(self._data, N_SUBSTEPS)
        # An unstable simulation (NaN/Inf, runaway speeds) restarts that hand from a fresh episode
        # start; the step reports it (sim_reset) and ends the episode as truncated, not failed.
        bad = self._unstable(t, started_at)
        self._check_overflow(t)
        if bool(bad.any()):
            idx = torch.nonzero(bad).flatten()
            self._restart(idx)
            self.sim_resets += int(idx.numel())
        out = self._flags(self._observation())
        out[keys.REWARD] = torch.zeros((*self.batch_size, 1), dtype=torch.float32, device=self.device)
        flag = bad.reshape(*self.batch_size, 1)
        out[keys.SIM_RESET] = flag
        out[keys.TRUNCATED] = flag.clone()
        out[keys.DONE] = flag.clone()
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            idx = torch.arange(self.num_envs, device=self.device)
        else:
            idx = torch.nonzero(mask.to(self.device).reshape(self.num_envs, -1).any(-1)).flatten()
        if idx.numel():
            self._restart(idx)
        out = self._flags(self._observation())
        out[keys.SIM_RESET] = torch.zeros((*self.batch_size, 1), dtype=torch.bool, device=self.device)
        return TensorDict(out, batch_size=self.batch_size, device=self.device)

    # --- episode starts -------------------------------------------------------------------------
    def _settle_batch(self) -> dict[str, torch.Tensor]:
        """``num_envs`` new episode starts, sampled and settled together in the pool's Warp batch;
        only those still on the palm (and finite) are returned."""
        d = self._pool_data
        t = self._views[id(d)]
        qpos, ctrl = sample_starts(self.hand, self._init_qpos, self.reset_options, self.rng, self.num_envs)
        self._reset_worlds(d, None)  # time 0, qvel 0, warm start 0, as the native backend's start states
        t["qpos"].copy_(torch.as_tensor(qpos, device=self.device))
        t["ctrl"].copy_(torch.as_tensor(ctrl, device=self.device))
        t["overflow"].zero_()
        self._substeps(d, N_SETTLE_STEPS * N_SUBSTEPS)
        settled_ok = ~self._unstable(t)
        self._forward(d)  # the first observation's sensors: those of the settled state
        ok = settled_ok & (t["qpos"][:, self._object_z] > RESET_MIN_HEIGHT) & torch.isfinite(t["sensordata"]).all(-1)
        t["overflow"].zero_()
        rows = {name: t[name][ok].clone() for name in ("time", "qpos", "qvel", "sensordata") + (("act",) if "act" in t else ())}
        rows["rest_ctrl"] = torch.as_tensor(ctrl, device=self.device)[ok]
        return rows

    def _take_starts(self, k: int) -> dict[str, torch.Tensor]:
        """The pool's next ``k`` settled starts, settling new batches while it has fewer."""
        for _ in range(MAX_RESET_TRIES):
            if self._pool is not None and self._pool["qpos"].shape[0] >= k:
                break
            fresh = self._settle_batch()
            self._pool = fresh if self._pool is None else {n: torch.cat([self._pool[n], fresh[n]]) for n in fresh}
        else:
            raise RuntimeError(f"could not start an episode with the object on the palm in {MAX_RESET_TRIES} tries")
        taken = {n: v[:k] for n, v in self._pool.items()}
        self._pool = {n: v[k:] for n, v in self._pool.items()}
        return taken

    def _restart(self, idx: torch.Tensor) -> None:
        """New episode starts for the hands ``idx`` (a long tensor); the other worlds are untouched."""
        starts = self._take_starts(int(idx.numel()))
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[idx] = True
        self._reset_worlds(self._data, mask)
        t = self._tensors
        for name in ("time", "qpos", "qvel", "sensordata") + (("act",) if "act" in t else ()):
            t[name][idx] = starts[name].to(t[name].dtype)
        self.rest_ctrl[idx] = starts["rest_ctrl"]

    def _set_seed(self, seed: int | None) -> None:
        self.rng = np.random.default_rng(seed)
        self._pool = None  # starts drawn from the old generator

    # --- for tests and tools ------------------------------------------------------------------
    def to_mjdata(self, index: int, data: mujoco.MjData) -> mujoco.MjData:
        """Put the physics state of env ``index`` into ``data`` (e.g. for rendering), forward-computed."""
        t = self._tensors
        data.time = float(t["time"][index])
        data.qpos[:] = t["qpos"][index].cpu().numpy()
        data.qvel[:] = t["qvel"][index].cpu().numpy()
        if "act" in t:
            data.act[:] = t["act"][index].cpu().numpy()
        data.ctrl[:] = t["ctrl"][index].cpu().numpy()
        mujoco.mj_forward(self.hand.model, data)
        return data

    def load_mjdata(self, index: int, data: mujoco.MjData, rest_ctrl: np.ndarray | None = None) -> None:
        """Put env ``index`` in the physics state of ``data`` (a MuJoCo C state, e.g. the native
        backend's) with its sensor readings; the other hands are untouched."""
        mask = torch.zeros(self.num_envs, dtype=torch.bool, device=self.device)
        mask[index] = True
        self._reset_worlds(self._data, mask)
        t = self._tensors
        t["time"][index] = float(data.time)
        t["qpos"][index] = torch.as_tensor(data.qpos, device=self.device)
        t["qvel"][index] = torch.as_tensor(data.qvel, device=self.device)
        if "act" in t:
            t["act"][index] = torch.as_tensor(data.act, device=self.device)
        t["sensordata"][index] = torch.as_tensor(data.sensordata, device=self.device)
        if rest_ctrl is not None:
            self.rest_ctrl[index] = torch.as_tensor(rest_ctrl, dtype=torch.float64, device=self.device)
