"""StableVecNorm: TorchRL's running observation normalization without its NaN on near-constant entries.

Why a subclass: ``VecNormV2`` keeps running moving averages of ``x`` and ``x**2`` and takes the
variance as ``E[x**2] - E[x]**2``. For an entry that barely moves (a wrist joint held at its target
for thousands of steps: mean -0.1745 rad, std 3e-4) the two terms agree to float32 precision, and
once the entry settles at a new value the two lerped averages stall on rounding residues of
opposite sign: the difference turns negative, its square root is NaN, and every hand of the batch
gets a NaN state at the same step. That stopped two rotate trainings at the thesis's budget
(~570k and ~770k frames) with "non-finite 'action' from hand(s) [0..31]" and finite weights. The
variance of a real signal is never negative, so clamping it at zero changes nothing else: every
entry whose difference is positive normalizes bit for bit as before (``eps`` floors the scale).
"""

from __future__ import annotations

from torchrl.envs import VecNormV2


class StableVecNorm(VecNormV2):
    """Policy sees the normalized observation, as with :class:`torchrl.envs.VecNormV2`; env receives
    nothing new (observation-only). The only change: the running variance is clamped at zero
    before its square root, so rounding cannot make it negative and the output NaN.

    Same arguments, state dict and checkpoints as ``VecNormV2`` (it is one, for ``isinstance``).

    Examples:
        Statistics as a stalled run leaves them: E[x**2] one rounding step below E[x]**2.

        >>> import torch
        >>> from tensordict import TensorDict
        >>> mean = torch.tensor([-0.1745])
        >>> stats = {"initialized": torch.tensor(True), "_extra_state": {
        ...     "loc.-|-.state": mean, "var.-|-.state": mean**2 - 1e-9, "count.-|-.state": torch.tensor(10**6)}}
        >>> td = TensorDict({"state": torch.full((2, 1), -0.1745)}, [2])
        >>> for cls in (VecNormV2, StableVecNorm):
        ...     norm = cls(in_keys=["state"], decay=0.9999, eps=1e-2, reduce_batch_dims=True)
        ...     _ = norm.load_state_dict(stats)
        ...     _ = norm.freeze()  # normalize only: the step below must not move the statistics
        ...     print(cls.__name__, norm._step(td.clone(), td.clone())["state"].flatten().tolist())
        VecNormV2 [nan, nan]
        StableVecNorm [0.0, 0.0]
    """

    def _norm(self, data, loc, var, count):
        # ``var`` here is the running E[x**2]; the parent subtracts loc**2 from it. Raising it to
        # loc**2 where rounding left it below makes that difference exactly zero, never negative.
        var = var.apply(lambda second_moment, mean: second_moment.maximum(mean.pow(2)), loc)
        return super()._norm(data, loc, var, count)
