"""The thesis's experiments: every one composes and plans; smoke runs through the real entry point
chain checkpoints and models, write reports and plots, and continue after an interruption."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

from torchhand.experiments import plan_jobs
from torchhand.training import load_checkpoint

from conftest import run_here, train_here

ROOT = Path(__file__).resolve().parents[1]
CONF = str(ROOT / "conf")
EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("exp*.yaml"))


def compose_exp(*overrides):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=["run_dir=/tmp/unused", *overrides])


def experiment(tmp_path, *overrides, timeout=900):
    return run_here("experiment", "budget=smoke", "seeds=1", f"experiment_dir={tmp_path}", f"hydra.run.dir={tmp_path}/.hydra",
                    *overrides)


def test_all_six_experiments_exist():
    """The thesis's six, and torchhand's seventh (issue 18: the representations)."""
    assert EXPERIMENTS == ["exp1_ppo_vs_sac", "exp2_cube", "exp3_curriculum", "exp4_forward_model",
                           "exp5_fm_vs_controller", "exp6_synergies", "exp7_representations", "exp7_representations_thesis"]


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_composes_and_plans(name, tmp_path):
    # exp7's 42 runs a seed are planned with two seeds in test_representations.py: one here
    seeds = 1 if name.startswith("exp7") else 2
    cfg = compose_exp(f"experiment={name}", "budget=smoke", f"seeds={seeds}", f"experiment_dir={tmp_path}")
    assert cfg.plan.name == name
    if cfg.plan.kind == "forward_model":
        assert set(cfg.plan.grid) == {"batch_size", "latent_dim"}
        return
    jobs = plan_jobs(cfg, [f"experiment={name}"])
    per_seed = len(cfg.plan.runs) * (len(cfg.plan.curriculum) if cfg.plan.kind == "curriculum" else len(cfg.plan.get("objects") or [1]))
    assert len(jobs) == seeds * per_seed and {j.seed for j in jobs} == set(range(seeds))
    assert all(j.frames == 2048 for j in jobs)
    if cfg.plan.kind == "curriculum":
        first, second = [j for j in jobs if j.run == "explore" and j.seed == 0][:2]
        assert first.init_from is None and second.init_from == first.dir / "checkpoints" / "last.pt"
        assert [j.label for j in jobs if j.run == "lift" and j.seed == 0] == ["Cube1", "Egg1", "Pen1", "Cube2", "Pen2", "Egg2", "Cube3"]


def test_paper_and_short_budgets_follow_the_thesis(tmp_path):
    paper = plan_jobs(compose_exp("experiment=exp2_cube", "seeds=1"), ["experiment=exp2_cube"])
    assert {j.run: j.frames for j in paper} == {"explore": 1_500_000, "rotate_z": 800_000, "rotate_x": 800_000,
                                               "rotate_z_shaped": 800_000, "lift": 700_000, "lift_tuned": 700_000, "lift_tuned_anneal": 700_000, "lift_tuned_drop": 700_000, "lift_tuned_adhoc": 700_000, "lift_updates3x": 700_000, "lift_full20": 700_000, "lift_full20_drop": 700_000,
                                               "explore_tuned": 1_500_000, "explore_study": 1_500_000, "rotate_z_tuned": 800_000, "rotate_z_explore": 800_000}
    short = plan_jobs(compose_exp("experiment=exp3_curriculum", "budget=short", "seeds=1"), ["experiment=exp3_curriculum"])
    assert {j.frames for j in short} == {20_000}
    with pytest.raises(ValueError, match="only=\\['walk'\\]"):
        plan_jobs(compose_exp("experiment=exp2_cube", "only=[walk]"), [])


def test_ppo_and_sac_train_equal_frames():
    """exp1 compares PPO and SAC on exactly the same frames (PPO batches 4096, SAC 1024: without
    equalizing, a 10,000-frame budget would give 12,288 vs 10,240)."""
    from torchhand.training.config import fit_budget

    for budget in ("paper", "short"):
        jobs = plan_jobs(compose_exp("experiment=exp1_ppo_vs_sac", f"budget={budget}", "seeds=1"), ["experiment=exp1_ppo_vs_sac"])
        frames = {j.run: j.frames for j in jobs}
        assert frames["explore_ppo"] == frames["explore_sac"] and frames["stabilize_ppo"] == frames["stabilize_sac"]
        for job in jobs:  # and that is what each run really trains: whole batches of its own algorithm
            cfg = compose_exp(*job.overrides, f"total_frames={job.frames}")
            assert fit_budget(cfg)[0].total_frames == job.frames
    assert frames == {"explore_ppo": 32768, "explore_sac": 32768, "stabilize_ppo": 12288, "stabilize_sac": 12288}


@pytest.mark.slow  # ~2-4 min: three experiments, a dozen processes (the default run plans them, above)
def test_curriculum_forward_model_and_comparison_chain(tmp_path):
    """exp3 (2 periods) -> exp4 (one grid point) -> exp5 (2 periods on exp4's model): smoke size."""
    short = ["plan.curriculum=[cube,egg]", "only=[explore]"]
    experiment(tmp_path, "experiment=exp3_curriculum", *short)
    exp3 = tmp_path / "exp3_curriculum" / "smoke"
    p0, p1 = exp3 / "explore" / "seed0" / "p0_cube", exp3 / "explore" / "seed0" / "p1_egg"
    meta1 = load_checkpoint(p1 / "checkpoints" / "last.pt")["meta"]
    assert f"init_from: {p0 / 'checkpoints' / 'last.pt'}" in meta1["config"]  # period 1 starts from period 0
    assert meta1["object"] == "egg"
    evals = json.loads((p1 / "eval.json").read_text())["results"]
    assert set(evals) == {"cube", "egg", "pen"}  # every object
    assert (p0 / "transitions" / "meta.json").is_file()  # explore data recorded on the way
    assert "Cube1" in (exp3 / "report.md").read_text() and (exp3 / "report.csv").is_file()
    assert list((exp3 / "plots").glob("*.png"))

    experiment(tmp_path, "experiment=exp4_forward_model", "plan.grid.batch_size=[256]", "plan.grid.latent_dim=[40]")
    exp4 = tmp_path / "exp4_forward_model" / "smoke"
    assert (exp4 / "batch_size256_latent_dim40" / "forward_model.pt").is_file()
    assert (exp4 / "fm_summary.md").is_file() and (exp4 / "plots" / "fm_loss.png").is_file()

    experiment(tmp_path, "experiment=exp5_fm_vs_controller", *short)
    exp5 = tmp_path / "exp5_fm_vs_controller" / "smoke"
    meta = load_checkpoint(exp5 / "explore" / "seed0" / "p1_egg" / "checkpoints" / "last.pt")["meta"]
    assert meta["obs_key"] == "latent" and meta["fm"] is not None
    report = (exp5 / "report.md").read_text()
    assert "Beside exp3_curriculum" in report and "average over periods (Table 4.10)" in report


def test_continuing_a_finished_or_interrupted_experiment(tmp_path):
    args = [sys.executable, "-m", "recipes.experiment", "experiment=exp2_cube", "budget=smoke", "seeds=1",
            "only=[explore,lift]", f"experiment_dir={tmp_path}", f"hydra.run.dir={tmp_path}/.hydra"]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    root = tmp_path / "exp2_cube" / "smoke"
    first = root / "explore" / "seed0" / "eval.json"
    deadline = time.time() + 600
    while not first.is_file() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert proc.poll() is None, proc.stderr.read()[-2000:]
    os.kill(proc.pid, signal.SIGKILL)  # during the second run
    proc.wait()
    # each job records its overrides as recipes.train's Hydra does: its own resume command stands alone
    from torchhand.training.train import Run, resume_command

    command = resume_command(None, Run(root / "explore" / "seed0"))
    assert "task=explore" in command and "seed=0" in command and "total_frames=" in command
    assert f"hydra.run.dir={root / 'explore' / 'seed0'}" in command and " run_dir=" not in command
    # composed from conf/config.yaml (the thesis's settings), so resumed from it, not from
    # recipes.train's conf/train.yaml, whose defaults are the tuned recipe
    assert command.startswith("python -m recipes.train --config-name=config ")
    stamp = first.stat().st_mtime_ns
    experiment(tmp_path, "experiment=exp2_cube", "only=[explore,lift]")
    assert first.stat().st_mtime_ns == stamp  # the finished run was not redone
    assert (root / "lift" / "seed0" / "eval.json").is_file() and (root / "report.md").is_file()


@pytest.mark.parametrize("name, run", [("exp1_ppo_vs_sac", "stabilize_ppo"), ("exp6_synergies", "human")])
def test_runs_experiments_at_smoke_budget(name, run, tmp_path):
    experiment(tmp_path, f"experiment={name}", f"only=[{run}]")
    report = (tmp_path / name / "smoke" / "report.md").read_text()
    assert f"| {run} |" in report and "cube trained" in report


def test_plot_recipe_on_a_run_directory(tmp_path):
    run_dir = tmp_path / "run"
    train_here(run_dir, "debug=smoke", "total_frames=2048")
    from recipes.plot import main as plot

    plot([str(run_dir)])
    assert list((run_dir / "plots").glob("*.png"))
    with pytest.raises(SystemExit) as stop:
        plot([str(tmp_path / "nope")])  # the recipe prints one line and exits 2: no traceback
    assert stop.value.code == 2


def test_plot_recipe_on_a_per_seed_file(tmp_path, capsys):
    """docs/data's per-seed files gather runs whose directories are gone: one figure per task,
    named after the file, with every seed's point and the IQM's interval."""
    from recipes.plot import main as plot
    from torchhand.experiments.stats import seed_summary

    def row(run, task, policy, values):
        summary = seed_summary(values)
        return {"run": run, "label": run, "object": "cube", "policy": policy, "task": task, "frames": 100,
                "seeds": list(range(len(values))), "metric_per_seed": values, "metric_mean": summary["mean"],
                "metric_iqm": summary["iqm"], "metric_iqm_ci": [summary["iqm_ci_low"], summary["iqm_ci_high"]]}

    path = tmp_path / "campaign.json"
    path.write_text(json.dumps({"experiment": "exp2_cube", "budget": "paper", "rows": [
        row("lift", "lift", "trained", [0.5, 0.6, 0.55, 0.58]), row("lift", "lift", "random", [0.01, 0.02, 0.01, 0.02]),
        row("explore", "explore", "trained", [11.0]),  # one seed: points, no interval (older files: NaN)
        {**row("explore", "explore", "random", [5.0]), "metric_iqm_ci": None},  # as seed_table writes it now
    ]}))
    plot([str(path), str(tmp_path / "out")])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["campaign_explore.png", "campaign_lift.png"]
    plot([str(path)])  # beside the file by default
    assert (tmp_path / "campaign_lift.png").stat().st_size > 10_000
    (tmp_path / "empty.json").write_text(json.dumps({"rows": []}))
    with pytest.raises(SystemExit) as stop:
        plot([str(tmp_path / "empty.json")])
    assert stop.value.code == 2 and re.match("plot: no rows in .*empty.json: a per-seed file holds", capsys.readouterr().err)


@pytest.mark.slow
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_every_experiment_runs_at_smoke_budget(name, tmp_path_factory):
    root = tmp_path_factory.getbasetemp() / "all_experiments"  # shared: exp4 reads exp3, exp5 reads exp4
    experiment(root, f"experiment={name}", timeout=3600)
    assert (root / name / "smoke" / ("fm_summary.md" if name.startswith("exp4") else "report.md")).is_file()


def test_seed_statistics_on_hand_made_results():
    """IQM, bootstrap CI and probability of improvement on per-seed values worked out by hand."""
    from torchhand.experiments.report import seed_table
    from torchhand.experiments.stats import bootstrap_ci, iqm, probability_of_improvement, seed_summary

    assert iqm([0.1, 0.5, 0.6, 0.9]) == pytest.approx(0.55)  # the middle two of four
    assert iqm([1, 2, 3, 4, 5, 6, 7, 8]) == pytest.approx(4.5)  # 3, 4, 5, 6
    lo, hi = bootstrap_ci([0.1, 0.5, 0.6, 0.9])
    assert 0.1 <= lo < 0.55 < hi <= 0.9  # inside the data's range, around the IQM
    assert all(v != v for v in bootstrap_ci([0.3]))  # NaN for one seed: no interval
    # the vectorized IQM (trim_mean along the resamples) against the one-resample-at-a-time loop
    # that any other statistic takes, on the same resamples
    for x in ([0.1, 0.5, 0.6, 0.9], [3.0, 1.0, 2.0, 7.0, 5.0]):
        assert bootstrap_ci(x, resamples=500) == pytest.approx(bootstrap_ci(x, lambda v: iqm(v), resamples=500), abs=1e-12)
    assert probability_of_improvement([0.7, 0.8], [0.5, 0.7]) == pytest.approx((1 + 0.5 + 1 + 1) / 4)
    assert probability_of_improvement([0.1], [0.9]) == 0.0
    s = seed_summary([0.2, 0.4, 0.6, 0.8])
    assert s["mean"] == pytest.approx(0.5) and s["std"] == pytest.approx(0.2236, rel=1e-3) and s["iqm"] == pytest.approx(0.5)

    def row(run, seeds, policy="trained"):
        return {"run": run, "label": run, "period": None, "object": "cube", "policy": policy, "task": "lift", "frames": 700,
                "seeds": len(seeds), "seed_list": " ".join(map(str, range(len(seeds)))),
                "metric_per_seed": " ".join(map(str, seeds)), "metric_iqm": iqm(seeds),
                "metric_iqm_ci_low": bootstrap_ci(seeds)[0], "metric_iqm_ci_high": bootstrap_ci(seeds)[1]}

    agg = [row("lift", [0.5, 0.6, 0.55, 0.65]), row("lift_tuned", [0.7, 0.9, 0.8, 0.6]), row("lift", [0.02] * 4, "random")]
    text, data = seed_table(agg, [("lift_tuned", "lift")])
    assert "0.5, 0.6, 0.55, 0.65" in text and "0.575 ± 0.056" in text  # per seed; mean ± population std
    imp = data["improvement"][0]
    # pairs tuned > thesis: 0.7, 0.9 and 0.8 beat all 4; 0.6 beats 0.5 and 0.55, ties 0.6 -> 14.5 / 16
    assert imp["p"] == pytest.approx(14.5 / 16) and imp["ci"][0] <= imp["p"] <= imp["ci"][1]
    assert [r["metric_per_seed"] for r in data["rows"]][0] == [0.5, 0.6, 0.55, 0.65]
    # one seed: no interval, written as null, so that seeds.json is strict JSON (NaN is not JSON)
    _, single = seed_table([row("lift", [0.5]), row("lift_tuned", [0.7])], [("lift_tuned", "lift")])
    assert single["rows"][0]["metric_iqm_ci"] is None and single["improvement"][0]["ci"] is None
    json.loads(json.dumps(single, allow_nan=False))  # raises on NaN


def test_a_bad_value_in_the_last_run_fails_before_the_first_trains(tmp_path):
    """Every job's config is validated when the experiment is planned: the error names the run and
    the key, and no run directory was written."""
    out = run_here("experiment", "experiment=exp1_ppo_vs_sac", "budget=smoke", "seeds=1", f"experiment_dir={tmp_path}",
                   f"hydra.run.dir={tmp_path}/.hydra", "+plan.runs.zz_last=['task=lift','env.num_envs=0']", check=False)
    assert out.returncode == 2 and "Traceback" not in out.stderr, out.stderr[-2000:]
    assert "run 'zz_last' (seed 0)" in out.stderr and "env.num_envs" in out.stderr
    assert not (tmp_path / "exp1_ppo_vs_sac" / "smoke" / "explore_ppo").exists()


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml") if p.stem not in EXPERIMENTS))
def test_every_planned_job_of_every_experiment_is_valid(name, tmp_path):
    """Beyond exp1-exp7 (planned above): every other experiment file (lift_objects, lift_drop,
    compile_check, ...) plans jobs whose configs pass the schema (plan_jobs validates each)."""
    cfg = compose_exp(f"experiment={name}", "budget=smoke", "seeds=1", f"experiment_dir={tmp_path}")
    if cfg.plan.kind == "forward_model":
        return
    jobs = plan_jobs(cfg, [f"experiment={name}"])
    assert jobs and all(j.seed == 0 for j in jobs)


def test_frames_to_reach_a_level_on_hand_made_curves(tmp_path):
    """Sample efficiency from event files written by hand: the trailing mean of 2 points first at
    the level (equal counts) at the frame worked out below; a seed that never gets there is '> N'."""
    from torch.utils.tensorboard import SummaryWriter

    from torchhand.experiments.efficiency import efficiency_table, frames_to_reach
    from torchhand.experiments.runner import Job

    # trailing means of 2: 0.05, 0.15, 0.25, 0.35 -> 0.3 first reached at the 4th point
    assert frames_to_reach([100, 200, 300, 400], [0.0, 0.3, 0.2, 0.5], 0.35, window=2) == 400.0
    assert frames_to_reach([100, 200, 300, 400], [0.0, 0.3, 0.2, 0.5], 0.25, window=2) == 300.0  # 0.25 >= 0.25
    assert frames_to_reach([100, 200], [0.6, 0.0], 0.5, window=3) == 100.0  # the first point alone
    assert frames_to_reach([100, 200], [0.6, 0.0], 0.7) is None
    with pytest.raises(ValueError, match="one length"):
        frames_to_reach([1, 2], [0.1], 0.5)
    with pytest.raises(ValueError, match="window=0"):
        frames_to_reach([1], [0.1], 0.5, window=0)

    curves = {("fast", 0): [0.1, 0.3, 0.5, 0.5], ("fast", 1): [0.5, 0.5, 0.5, 0.5],
              ("slow", 0): [0.0, 0.0, 0.1, 0.1], ("slow", 1): [0.0, 0.2, 0.4, 0.6]}
    jobs = []
    for (run, seed), values in curves.items():
        run_dir = tmp_path / run / f"seed{seed}"
        writer = SummaryWriter(str(run_dir))
        for i, v in enumerate(values):
            writer.add_scalar("train/off_palm", v, (i + 1) * 1000)
        writer.close()
        jobs.append(Job(run=run, seed=seed, dir=run_dir, overrides=["task=lift"], frames=4000, object="cube"))
    text, rows = efficiency_table(jobs, {"lift": 0.4}, {"fast": "lift", "slow": "lift"}, window=2)
    by_run = {r["run"]: r for r in rows}
    # fast: seed 0 means 0.1, 0.2, 0.4 -> 3000; seed 1 at once -> 1000; median 2000
    assert by_run["fast"]["frames"] == [3000.0, 1000.0] and by_run["fast"]["median"] == 2000.0
    # slow: seed 0 never (means up to 0.1); seed 1 means 0, 0.1, 0.3, 0.5 -> 4000; median unknown
    assert by_run["slow"]["frames"] == [None, 4000.0] and by_run["slow"]["median"] is None
    assert "0: > 4,000, 1: 4,000" in text and "| > 4,000 |" in text and "0: 3,000, 1: 1,000" in text
    # a level per object: the cube's here; a run on an object without a level is left out
    jobs[2].object = jobs[3].object = "egg"  # slow's seeds
    _, rows = efficiency_table(jobs, {"lift": {"cube": 0.4, "egg": 0.05}}, {"fast": "lift", "slow": "lift"}, window=2)
    by_run = {r["run"]: r for r in rows}
    assert by_run["fast"]["frames"] == [3000.0, 1000.0] and by_run["fast"]["level"] == 0.4
    # slow at 0.05: seed 0 means 0, 0, 0.05 -> 3000; seed 1 means 0, 0.1 -> 2000
    assert by_run["slow"]["frames"] == [3000.0, 2000.0] and by_run["slow"]["level"] == 0.05
    assert [r["run"] for r in efficiency_table(jobs, {"lift": {"cube": 0.4}}, {"fast": "lift", "slow": "lift"})[1]] == ["fast"]
    with pytest.raises(ValueError, match=r"plan.efficiency.lift: 'high' is not a number"):
        efficiency_table(jobs, {"lift": "high"}, {"fast": "lift", "slow": "lift"})
    for job in jobs[2:]:
        job.object = "cube"
    # the curves behind the table, drawn when the experiment's config asks for the table
    from omegaconf import OmegaConf

    from torchhand.experiments.plots import plot_experiment

    OmegaConf.save(OmegaConf.create({"plan": {"name": "x", "efficiency": {"lift": 0.4}}}), tmp_path / "config.yaml")
    written = plot_experiment(tmp_path)
    assert tmp_path / "plots" / "efficiency_lift.png" in written
    OmegaConf.save(OmegaConf.create({"plan": {"name": "x", "efficiency": {"lift": {"cube": 0.4, "egg": 0.2}}}}), tmp_path / "config.yaml")
    assert tmp_path / "plots" / "efficiency_lift.png" in plot_experiment(tmp_path)  # a dashed line per object's level
    OmegaConf.save(OmegaConf.create({"plan": {"name": "x"}}), tmp_path / "config.yaml")
    (tmp_path / "plots" / "efficiency_lift.png").unlink()
    with pytest.raises(FileNotFoundError, match="no TensorBoard logs"):  # no levels: no efficiency plot, and no reward curves here
        plot_experiment(tmp_path)
    # and the report's section, from the same jobs
    from torchhand.experiments.report import write_report

    stats = {"mean": 0.5, "std": 0.1, "max": 0.9, "min": 0.1}
    for job in jobs:
        entry = {p: {q: stats for q in ("metric", "episode_reward", "episode_length")} for p in ("trained", "random")}
        (job.dir / "eval.json").write_text(json.dumps({"task": "lift", "frames": 4000, "results": {"cube": entry}}))
    cfg = OmegaConf.create({"budget": "smoke", "plan": {"name": "x", "kind": "runs", "efficiency": {"lift": 0.4}}})
    write_report(cfg, jobs, tmp_path)
    report = (tmp_path / "report.md").read_text()
    # the report's trailing mean is of 10 batches: fast's seed 0 (means 0.1, 0.2, 0.3, 0.35) never gets there
    assert "## Sample efficiency" in report and "| fast | 0.4 | 0: > 4,000, 1: 1,000 | > 4,000 |" in report
    assert json.loads((tmp_path / "seeds.json").read_text())["efficiency"][0]["frames"] == [None, 1000.0]


def test_a_stages_experiment_chains_its_stages_and_scales_their_stops(tmp_path):
    """rotate_two_stage: per object a spin stage then a goal stage from its last.pt; stop_frames
    scales with the budget like total_frames (1,597,440 of 2M at paper is 159,744 of 200k at short)."""
    cfg = compose_exp("experiment=rotate_two_stage", "budget=short", "seeds=[0,1]", f"experiment_dir={tmp_path}")
    jobs = plan_jobs(cfg, ["experiment=rotate_two_stage"])
    assert [j.run for j in jobs if j.seed == 0] == [f"{axis}_{obj}.{stage}" for axis in ("z", "x")
                                                    for obj in ("cube", "egg", "pen") for stage in ("spin", "goal")]
    spin, goal = (j for j in jobs if j.seed == 1 and j.run.startswith("z_egg."))
    assert (spin.frames, spin.stop_frames, spin.init_from) == (200000, 159744, None)
    assert (goal.frames, goal.stop_frames) == (40000, None) and goal.init_from == spin.dir / "checkpoints" / "last.pt"
    assert spin.dir == tmp_path / "rotate_two_stage" / "short" / "z_egg.spin" / "seed1"
    assert not any(o.startswith("stop_frames=") for o in spin.overrides)  # the scaled value replaces the stage's
    paper = plan_jobs(compose_exp("experiment=rotate_two_stage", "budget=paper", "seeds=1", f"experiment_dir={tmp_path}"))
    assert {(j.frames, j.stop_frames) for j in paper if j.run.endswith(".spin")} == {(2000000, 1597440)}


def test_a_stages_experiment_runs_end_to_end_at_smoke_budget(tmp_path):
    """Through recipes.experiment: the spin stage stops early with its own evaluation, the goal
    stage starts from that policy, and the report has a row per stage."""
    # 4096-frame stages of 512-frame batches: the spin stage's stop (0.8 of its frames) falls
    # between batches of its own (at the smoke budget's 2048 it rounds up to the end)
    experiment(tmp_path, "experiment=rotate_two_stage", "plan.objects=[egg]", "only=[z]", "budgets.smoke.frames=4096",
               "algo.frames_per_batch=512")
    root = tmp_path / "rotate_two_stage" / "smoke"
    spin = load_checkpoint(root / "z_egg.spin" / "seed0" / "checkpoints" / "last.pt")["meta"]
    assert (spin["frames"], spin["total_frames"]) == (3584, 4096)  # stopped at 3277 of 4096, rounded to a batch
    goal = load_checkpoint(root / "z_egg.goal" / "seed0" / "checkpoints" / "last.pt")["meta"]
    assert f"init_from: {root / 'z_egg.spin' / 'seed0' / 'checkpoints' / 'last.pt'}" in goal["config"]
    assert (root / "z_egg.goal" / "seed0" / "checkpoints" / "best.pt").is_file()
    report = (root / "report.md").read_text()
    assert "| z_egg.spin |" in report and "| z_egg.goal |" in report
