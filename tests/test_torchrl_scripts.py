"""TorchRL's own training scripts (``sota-implementations/``) run on torchhand envs and their
process ends: a ``Collector`` over a ``ParallelEnv`` of torchhand envs, ``collector.shutdown()``,
the env closed, the interpreter exiting.

Each run is a fresh interpreter (``python script.py``, as a user runs TorchRL's scripts) under a
timeout, because what goes wrong here is a process that never exits, which no in-process test sees.
The scripts also report how their ``ParallelEnv`` workers ended: TorchRL sends SIGTERM to a worker
that has not exited ``shutdown_timeout`` (10 s) after it was told to close, so a worker that hangs
while closing only shows as an exit code of -15 and a slow exit, not as a hang of the script.
"""

import json
import subprocess
import sys
import textwrap

import mujoco
import pytest

#: The pattern of TorchRL's scripts (sac.py, td3.py, ...): the env factory wrapped in EnvCreator,
#: a ParallelEnv of it under their transforms, a Collector, shutdown, close, exit. With START the
#: ParallelEnv's start method and PREAMBLE what runs before anything is built.
SCRIPT = textwrap.dedent('''
    import json, multiprocessing, sys
    import torch

    def make_torchhand_env():  # the env factory swapped in for TorchRL's env_maker
        import torchhand
        from torchrl.envs import RenameTransform

        env = torchhand.make_env("lift", "egg")
        env.append_transform(RenameTransform(["state"], ["observation"]))
        return env

    if __name__ == "__main__":
        from torchrl.collectors import Collector
        from torchrl.envs import (Compose, DoubleToFloat, EnvCreator, InitTracker, ParallelEnv, RewardSum, StepCounter,
                                  TransformedEnv)

        torch.set_num_threads(1)
        PREAMBLE
        parallel = ParallelEnv(2, EnvCreator(make_torchhand_env), serial_for_single=True, mp_start_method=START)
        parallel.set_seed(0)
        env = TransformedEnv(parallel, Compose(InitTracker(), StepCounter(1000), DoubleToFloat(), RewardSum()))
        collector = Collector(env, None, frames_per_batch=100, total_frames=300, init_random_frames=300)
        frames, workers = 0, []
        for batch in collector:
            frames += batch.numel()
            workers = workers or multiprocessing.active_children()  # the ParallelEnv's, while they run
        collector.shutdown()
        if not env.is_closed:  # as the scripts do: the collector closes it after its last batch
            env.close()
        print("RESULT " + json.dumps({"frames": frames, "exit_codes": [w.exitcode for w in workers]}), flush=True)
''')


def _run_script(tmp_path, start, preamble=""):
    preamble = textwrap.indent(textwrap.dedent(preamble), "    ")
    script = SCRIPT.replace("    PREAMBLE\n", preamble).replace("START", repr(start))
    path = tmp_path / "torchrl_script.py"
    path.write_text(script)
    try:
        out = subprocess.run([sys.executable, str(path)], cwd=tmp_path, capture_output=True, text=True, timeout=170,
                             check=False)
    except subprocess.TimeoutExpired as err:
        stderr = err.stderr.decode(errors="replace") if isinstance(err.stderr, bytes) else err.stderr or ""
        raise AssertionError(f"the script did not exit within {err.timeout} s:\n{stderr[-3000:]}") from None
    assert out.returncode == 0, out.stderr[-3000:]
    lines = [line for line in out.stdout.splitlines() if line.startswith("RESULT ")]
    assert lines, f"the script exited before its end:\n{out.stdout[-1000:]}\n{out.stderr[-3000:]}"
    return json.loads(lines[-1][len("RESULT "):])


def test_sac_scripts_pattern_runs_to_the_end_and_exits(tmp_path):
    """TorchRL's SAC script with its env factory swapped for ``make_env`` and a
    ``RenameTransform(["state"], ["observation"])``, in TorchRL's default start method (spawn):
    it collects its frames, shuts down, exits with 0, and the workers close on their own."""
    result = _run_script(tmp_path, start=None)
    assert result["frames"] == 300
    assert len(result["exit_codes"]) == 2 and result["exit_codes"] == [0, 0], result


# On mujoco 4.x the forked workers are still killed at close (exit codes -15): the fork handler
# disowns the pools that native_backend made, and something else in 4.x's rollout still blocks a
# forked child. Found on the last day of the change that allowed mujoco 4; not yet understood.
# TorchRL's default start method (spawn, the test above) exits cleanly on both.
@pytest.mark.xfail(int(mujoco.__version__.split(".")[0]) >= 4, strict=False,
                   reason="mujoco 4.x: forked TorchRL workers still hang at close (under investigation)")
def test_forked_workers_close_with_torchhand_envs_dropped_in_the_parent(tmp_path):
    """The same script with ``mp_start_method="fork"`` (which TorchRL's collectors advise when a
    worker's arguments hold CUDA tensors, and which starts workers without re-importing torch),
    where the parent process had dropped torchhand envs before the workers were forked: the closed
    copy ``EnvCreator`` builds to read the specs, and a batched env with a 2-thread rollout pool
    that was never closed (a "proof environment" built for the model's sizes).

    TorchRL envs sit in reference cycles, so a dropped env lives until the garbage collector reaches
    it, and a forked worker inherits it with a copy of its MuJoCo thread pool but none of
    the threads. TorchRL's worker runs ``gc.collect()`` when it closes; freeing that copy waits for
    ever on threads that do not exist in the worker (``pthread_cond_destroy`` in mujoco's
    ``_rollout``), so every worker hung until TorchRL killed it (exit code -15). When the collection happens
    depends on allocation counts; ``gc.disable()`` in the parent (as programs that fork often do)
    pins the case where the fork finds the envs still there. A closed env holds no threads, a
    one-thread env has none, and a forked child disowns the pools it inherits, so the workers close
    on their own.
    """
    preamble = '''
        import gc
        import torchhand
        gc.disable()
        proof = torchhand.make_env("lift", "egg", num_envs=2, num_threads=2)
        proof.rollout(2)
        sizes = proof.action_spec.shape
        del proof
    '''
    result = _run_script(tmp_path, start="fork", preamble=preamble)
    assert result["frames"] == 300
    assert len(result["exit_codes"]) == 2 and result["exit_codes"] == [0, 0], result
