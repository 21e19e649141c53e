"""The commands as a user runs them: Hydra's own flags anywhere, and one error path for mistakes.

Every ``python -m recipes.*`` and ``torchhand-*`` command answers bad input with one line naming
the key that was wrong (``<command>: key=value: ...``), exit status 2 and no Python traceback;
``--cfg job``, ``--help`` and ``--info`` work after an override, as they do in any Hydra app.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import run_here, zero_rows

ROOT = Path(__file__).resolve().parents[1]
#: the installed console scripts sit beside the interpreter that runs the tests (pip install -e .)
SCRIPTS = Path(sys.executable).parent


def _process(command, *args, cwd=None, timeout=300):
    """``python -m recipes.<command> args`` (``command`` a recipe, run in the clone) or
    ``torchhand-<command> args`` (from ``cwd``, any directory), in a fresh process."""
    if command.startswith("torchhand-"):
        exe = shutil.which(command, path=str(SCRIPTS)) or shutil.which(command)
        if exe is None:
            pytest.skip(f"{command} is not installed (pip install -e .)")
        argv = [exe, *args]
    else:
        argv, cwd = [sys.executable, "-m", f"recipes.{command}", *args], ROOT
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, timeout=timeout, env={**os.environ})


def _run(command, *args, cwd=None):
    """A recipe's Hydra application in this process with ``sys.argv`` as ``python -m recipes.<command>
    args`` gives it (``run_here``: the same entry point, argv handling, composition, exit status and
    messages; an uncaught exception reaches stderr as a traceback, as in a process), without the
    ~10 s of a fresh interpreter per case; an installed ``torchhand-*`` command in a process. Each
    recipe also runs as a real process below (``test_a_recipe_process_...``)."""
    if command.startswith("torchhand-"):
        return _process(command, *args, cwd=cwd)
    return run_here(command, *args, check=False)


@pytest.fixture(scope="module")
def random_bytes(tmp_path_factory):
    path = tmp_path_factory.mktemp("bad") / "random.pt"
    path.write_bytes(os.urandom(4096))
    return path


@pytest.fixture(scope="module")
def boolean_touch_dataset(tmp_path_factory):
    """An (empty) dataset recorded with touch=boolean: a collect with continuous touch must refuse it."""
    from torchhand.data import TransitionWriter

    path = tmp_path_factory.mktemp("bad") / "boolean"
    TransitionWriter(path, [("touch", 92)], tasks=["explore"], info={"policy": "random", "touch": "boolean", "synergy": "adhoc"})
    return path


@pytest.fixture(scope="module")
def ten_rows_dataset(tmp_path_factory):
    """A dataset of ten (zero) rows: too few to train a forward model on three of them."""
    from torchhand.data import TransitionWriter

    path = tmp_path_factory.mktemp("bad") / "ten"
    with TransitionWriter(path, [("touch", 3)], tasks=["explore"]) as writer:
        writer.add(zero_rows(10))
    return path


#: (command, its overrides, the key the message must name, a phrase of the message)
BAD_INPUT = [
    ("train", ["checkpoint=does/not/exist.pt"], "checkpoint=does/not/exist.pt", "no checkpoint at"),
    ("train", ["init_from=zoo:nope", "debug=smoke"], "init_from=zoo:nope", "no zoo policy 'nope'"),
    ("train", ["checkpoint={random}"], "checkpoint=", "not a torch checkpoint"),
    ("train", ["task=lfit"], "task=lfit", "choose one of: explore, lift, rotate, stabilize"),
    ("train", ["seed=abc"], "seed='abc'", "an integer >= 0"),
    ("train", ["env.num_envs=0"], "env.num_envs=0", "an integer >= 1"),
    # what make_env refuses of the task's options, named by their config keys
    ("train", ["task=rotate", "task.train_options.goal_timeout=-3"], "task.train_options.goal_timeout=-3",
     "a positive number of steps per goal"),
    ("train", ["task=rotate", "task.train_options.start_turn_axis=w"], "task.train_options.start_turn_axis='w'",
     "one of 'x', 'y', 'z'"),
    ("train", ["task=rotate", "task.options.axis=w"], "task.options.axis='w'", "unknown rotation axis"),
    ("train", ["task=lift", "+task.options.position_std=-1"], "task.options.position_std=-1", "must be >= 0"),
    ("train", ["task=lift", "+task.options.axis=z"], "task.options", "unknown option(s) ['axis']"),
    ("train", ["task=lift", "+task.options.weights.speed=1"], "task.options.weights.speed=1", "unknown reward terms ['speed']"),
    ("train", ["task=lift", "task.options.weights.drop=abc"], "task.options.weights.drop='abc'", "a reward weight is a finite number"),
    ("evaluate", ["checkpoint=does/not/exist.pt"], "checkpoint=does/not/exist.pt", "no checkpoint at"),
    ("evaluate", ["checkpoint=zoo:nope"], "checkpoint=zoo:nope", "no zoo policy 'nope'"),
    ("evaluate", ["checkpoint={random}"], "checkpoint=", "not a torch checkpoint"),
    ("evaluate", ["checkpoint=zoo:lift-cube", "seed=abc"], "seed='abc'", "an integer >= 0"),
    ("evaluate", ["checkpoint=zoo:lift-cube", "episodes=-1"], "episodes=-1", "an integer >= 1"),
    ("evaluate", ["checkpoint=zoo:lift-cube", "object=glass"], "object", "glass"),
    ("render", ["checkpoint=zoo:nope"], "checkpoint=zoo:nope", "no zoo policy 'nope'"),
    ("render", ["checkpoint=does/not/exist.pt"], "checkpoint=does/not/exist.pt", "no checkpoint at"),
    ("render", ["checkpoint={random}"], "checkpoint=", "not a torch checkpoint"),
    ("render", ["episodes=-1"], "episodes=-1", "an integer >= 1"),
    ("render", ["seed=abc"], "seed='abc'", "an integer >= 0"),
    ("experiment", ["experiment=exp2_cube", "task=lfit"], "task=lfit", "no such task"),
    ("experiment", ["experiment=exp_nope"], "experiment=exp_nope", "no such experiment"),
    ("experiment", ["experiment=exp2_cube", "seed=abc"], "seed='abc'", "an integer >= 0"),
    ("tune", [], "tune=<name>", "no study selected"),
    ("tune", ["tune=lfit_cube"], "tune=lfit_cube", "no such tune (did you mean lift_cube?)"),
    ("tune", ["tune=smoke", "seed=abc"], "seed='abc'", "an integer >= 0"),
    ("collect", ["objects=[cube,glass]"], "objects=['cube', 'glass']", "unknown object 'glass'"),
    ("collect", ["frames=0"], "frames=0", "an integer >= 1"),
    ("collect", ["task=lfit"], "task='lfit'", "one of explore, lift, rotate, stabilize"),
    ("collect", ["synergy=adhok"], "synergy='adhok'", "one of adhoc"),
    ("collect", ["policy=does/not/exist.pt"], "policy=does/not/exist.pt", "policy=does/not/exist.pt: no checkpoint at"),
    ("collect", ["objects=[cube,cube]"], "objects=['cube', 'cube']", "named twice"),
    ("collect", ["objects=[]"], "objects=[]", "name at least one object"),
    ("collect", ["policy=zoo:nope"], "policy=zoo:nope", "no zoo policy 'nope'"),
    ("collect", ["out={boolean}"], "out=", "touch=boolean (this command: continuous)"),
    ("train_fm", ["dataset=does/not/exist"], "dataset=does/not/exist", "no transition dataset at"),
    ("train_fm", ["dataset={boolean}", "latent_dim=0"], "latent_dim=0", "an integer >= 1"),
    ("train_fm", ["dataset={boolean}", "test_fraction=1.0"], "test_fraction=1.0", "a number > 0 and < 1"),
    ("train_fm", ["dataset={ten}", "max_transitions=3"], "3 transitions", "too few to split"),
    ("train_fm", ["dataset={boolean}"], "dataset=", "holds no complete chunk yet"),
]


@pytest.mark.parametrize("command, args, key, phrase", BAD_INPUT,
                         ids=[f"{c}-{' '.join(a)}" for c, a, _, _ in BAD_INPUT])
def test_bad_input_is_one_message_naming_the_key_and_exit_2(command, args, key, phrase, random_bytes, boolean_touch_dataset,
                                                           ten_rows_dataset, tmp_path):
    args = [a.format(random=random_bytes, boolean=boolean_touch_dataset, ten=ten_rows_dataset) for a in args]
    # where a job would start, Hydra's record goes to the test's directory, not the clone's outputs/
    where = {"train": [f"hydra.run.dir={tmp_path}"], "experiment": [f"hydra.run.dir={tmp_path}", f"experiment_dir={tmp_path}"],
             "tune": [f"hydra.run.dir={tmp_path}", f"tune_dir={tmp_path}"], "train_fm": [f"hydra.run.dir={tmp_path}"],
             "collect": [] if any(a.startswith("out=") for a in args) else [f"out={tmp_path / 'data'}"]}.get(command, [])
    out = _run(command, *args, *where)
    assert out.returncode == 2, (out.returncode, out.stderr[-3000:])
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    assert key in out.stderr and phrase in out.stderr, out.stderr[-3000:]
    assert out.stderr.startswith(f"{command}: "), out.stderr[:600]


#: the recipes that take plain arguments, not Hydra overrides: (recipe, argv, a phrase of the message)
ARGV_BAD_INPUT = [
    ("summarize", ["{tmp}/nope"], "no sweep directory"),
    ("summarize", [], "usage: python -m recipes.summarize SWEEP_DIR"),
    ("summarize", ["{tmp}/sweep"], "eval.json is not valid JSON"),
    ("plot", ["{tmp}/nope"], "no directory"),
    ("plot", ["{tmp}/nope.json"], "no directory"),
    ("plot", [], "usage: python -m recipes.plot"),
    ("plot", ["{tmp}/bad.json"], "bad.json is not valid JSON"),
    ("plot", ["{tmp}/list.json"], "list.json holds a list, not a per-seed file"),
    ("demo", ["task=lfit"], "task=lfit: unknown task 'lfit'"),
    ("demo", ["object=glass"], "object=glass: unknown object 'glass'"),
    ("demo", ["episodes=0"], "episodes=0: an integer >= 1"),
    ("demo", ["seed=abc"], "seed='abc': an integer >= 0"),
    ("demo", ["colour=red"], "unknown option(s) ['colour']"),
    ("demo", ["lift"], "'lift' is not key=value"),
    ("demo", ["episodes=[1"], "cannot read 'episodes=[1' as key=value pairs"),
]


@pytest.mark.parametrize("recipe, argv, phrase", ARGV_BAD_INPUT, ids=[f"{r}-{' '.join(a)}" for r, a, _ in ARGV_BAD_INPUT])
def test_plain_argument_recipes_share_the_error_path(recipe, argv, phrase, tmp_path, capsys):
    import importlib

    main = importlib.import_module(f"recipes.{recipe}").main
    (tmp_path / "bad.json").write_text("{not json")
    (tmp_path / "list.json").write_text("[1, 2]")
    (tmp_path / "sweep" / "0_run").mkdir(parents=True)
    (tmp_path / "sweep" / "0_run" / "eval.json").write_text('{"results": ')  # cut short
    with pytest.raises(SystemExit) as stop:
        main([a.format(tmp=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert stop.value.code == 2, err
    assert err.startswith(f"{recipe}: ") and phrase in err and "Traceback" not in err, err


def test_a_plain_argument_recipe_process_exits_2_without_a_traceback(tmp_path):
    out = _process("summarize", str(tmp_path / "nope"))
    assert out.returncode == 2 and out.stderr.startswith("summarize: no sweep directory") and "Traceback" not in out.stderr, out.stderr


@pytest.mark.parametrize("command", ["train", "torchhand-train", "torchhand-evaluate", "collect", "torchhand-collect",
                                     "train_fm", "torchhand-train-fm"])
def test_the_console_scripts_share_the_error_path(command, tmp_path):
    bad = {"train": ["task=lfit"], "evaluate": ["checkpoint=zoo:nope"], "collect": ["frames=0", f"out={tmp_path}"],
           "train_fm": [f"dataset={tmp_path / 'none'}"]}[command.removeprefix("torchhand-").replace("-", "_")]
    out = _process(command, *bad, f"hydra.run.dir={tmp_path}", cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr[-3000:]
    assert out.stderr.startswith(f"{command.removeprefix('torchhand-').replace('-', '_')}: "), out.stderr[:300]


#: every entry point, with an override of its own config before Hydra's flag
ENTRY_POINTS = [("train", "seed=3"), ("evaluate", "episodes=3"), ("render", "episodes=1"),
                ("experiment", "seed=1"), ("tune", "seed=1"), ("collect", "synergy=full20"), ("train_fm", "latent_dim=3"),
                ("torchhand-train", "seed=3"), ("torchhand-render", "episodes=1")]


@pytest.mark.parametrize("flag", [["--cfg", "job"], ["--help"], ["--info"]], ids=["cfg-job", "help", "info"])
@pytest.mark.parametrize("command, override", ENTRY_POINTS, ids=[c for c, _ in ENTRY_POINTS])
def test_hydra_flags_after_an_override(command, override, flag, tmp_path):
    """Hydra users put flags anywhere: ``task=lift --cfg job``. The job keeps its name (``train``,
    not ``cli``), which names its output directories."""
    out = _run(command, "task=lift", override, *flag, cwd=tmp_path) if command.endswith("train") else \
        _run(command, override, *flag, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "unrecognized arguments" not in out.stderr
    if flag == ["--cfg", "job"]:
        key, _, value = override.partition("=")
        assert f"{key}: {value}" in out.stdout


def test_the_job_is_named_after_the_command(tmp_path):
    out = _process("train", "task=lift", "--cfg", "hydra", cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    job = out.stdout.split("\n  job:\n", 1)[1]
    assert job.splitlines()[0].strip() == "name: train"


@pytest.mark.parametrize("command, args", [
    ("train", ["task=lift", "seed=3", "--cfg", "job"]), ("evaluate", ["episodes=3", "--help"]),
    ("render", ["episodes=1", "--info"]), ("experiment", ["seed=1", "--cfg", "job"]), ("tune", ["seed=1", "--help"]),
], ids=["train", "evaluate", "render", "experiment", "tune"])
def test_a_recipe_process_takes_hydras_flags_after_an_override(command, args, tmp_path):
    """The cases above in this process; here each recipe as ``python -m recipes.<command>`` runs it."""
    out = _process(command, *args, cwd=tmp_path)
    assert out.returncode == 0 and "unrecognized arguments" not in out.stderr, out.stderr[-3000:]
