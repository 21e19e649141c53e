"""torchhand.experiments.campaign: a seed's eval.json into the campaign's per-seed file, the row
statistics and probabilities of improvement recomputed from the per-seed values, and ``--check``
on the shipped file."""

import json

import pytest

from torchhand.experiments.campaign import CampaignError, add_seed, differences, main, parse_spec, recompute

from conftest import ROOT

SHIPPED = ROOT / "docs" / "data" / "exp2_cube_paper_campaign_seeds.json"


def row(run, policy, seeds, values):
    return {"run": run, "label": run, "object": "cube", "policy": policy, "task": "lift", "seeds": seeds,
            "metric_per_seed": values}


def campaign():
    """Two runs: ``new`` with seeds 0-2, ``old`` with seeds 0-1; a PoI of new over old."""
    return {"experiment": "exp_x", "budget": "paper",
            "rows": [row("new", "trained", [0, 1, 2], [1.0, 2.0, 3.0]), row("new", "random", [0, 1, 2], [0.1, 0.1, 0.1]),
                     row("old", "trained", [0, 1], [0.5, 2.5]), row("old", "random", [0, 1], [0.1, 0.2])],
            "probability_of_improvement": [{"x": "new", "y": "old"}], "sources": {}}


def write_eval(path, trained, random, episodes=1000):
    path.parent.mkdir(parents=True, exist_ok=True)
    res = {p: {"metric": {"mean": v, "std": 0.5}, "episodes": episodes} for p, v in (("trained", trained), ("random", random))}
    path.write_text(json.dumps({"task": "lift", "frames": 700416, "results": {"cube": res},
                                "provenance": {"commit": "abc1234", "torch_threads": 2, "cpu": "test cpu"}}))
    return path


def test_a_seed_from_its_eval_json_goes_into_both_rows_and_every_derived_number_follows(tmp_path):
    ev = write_eval(tmp_path / "new" / "seed3" / "eval.json", trained=10.0, random=0.1234564)
    doc = add_seed(campaign(), "new", 3, ev)
    trained, random = doc["rows"][0], doc["rows"][1]
    assert trained["seeds"] == [0, 1, 2, 3] and trained["metric_per_seed"] == [1.0, 2.0, 3.0, 10.0]
    assert random["metric_per_seed"] == [0.1, 0.1, 0.1, 0.123456]  # six decimals
    assert trained["metric_mean"] == 4.0
    assert trained["metric_seed_std"] == pytest.approx(3.5355339, abs=1e-6)  # population std of 1, 2, 3, 10
    assert trained["metric_iqm"] == 2.5  # the middle two of four
    low, high = trained["metric_iqm_ci"]
    assert 1.0 <= low < 2.5 < high <= 10.0
    # new (1, 2, 3, 10) over old (0.5, 2.5): 6 of 8 pairs
    poi = doc["probability_of_improvement"][0]
    assert poi["probability_of_improvement"] == 0.75 and (poi["n_x"], poi["n_y"]) == (4, 2)
    assert doc["sources"]["new/seed3"] == {"eval.json": str(ev), "frames": 700416, "episodes": 1000,
                                           "commit": "abc1234", "threads": 2, "cpu": "test cpu"}
    # the other run is untouched; a seed added again replaces its value instead of adding a row entry
    assert doc["rows"][2]["metric_per_seed"] == [0.5, 2.5]
    ev.write_text(ev.read_text().replace("10.0", "4.0"))
    doc = add_seed(doc, "new", 3, ev)
    assert doc["rows"][0]["metric_per_seed"] == [1.0, 2.0, 3.0, 4.0] and doc["rows"][0]["metric_mean"] == 2.5


def test_one_seed_has_no_interval_and_json_keeps_no_nan():
    doc = campaign()
    doc["rows"][2:] = [row("old", "trained", [0], [0.5]), row("old", "random", [0], [0.1])]
    recompute(doc)
    assert doc["rows"][2]["metric_iqm_ci"] is None and doc["rows"][2]["metric_seed_std"] == 0.0
    assert doc["probability_of_improvement"][0]["ci"] is None
    assert "NaN" not in json.dumps(doc)


def test_the_shipped_campaign_file_follows_from_its_seeds_and_check_finds_a_changed_number(tmp_path, capsys):
    assert main([str(SHIPPED), "--check"]) == 0
    doc = json.loads(SHIPPED.read_text())
    assert differences(doc, recompute(json.loads(SHIPPED.read_text()))) == []
    tampered = tmp_path / "c.json"
    doc["rows"][0]["metric_mean"] += 0.01
    doc["probability_of_improvement"][0]["probability_of_improvement"] = 0.5
    tampered.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main([str(tampered), "--check"]) == 1
    out = capsys.readouterr().out
    assert "metric_mean" in out and "probability_of_improvement" in out and "2 number(s)" in out
    assert json.loads(tampered.read_text()) == doc  # --check writes nothing


def test_the_command_adds_a_seed_from_the_root_and_rewrites_the_file(tmp_path, capsys):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(recompute(campaign())))
    write_eval(tmp_path / "runs" / "old" / "seed2" / "eval.json", trained=4.0, random=0.1)
    assert main([str(path), "old/seed2", "--root", str(tmp_path / "runs")]) == 0
    doc = json.loads(path.read_text())
    assert doc["rows"][2]["metric_per_seed"] == [0.5, 2.5, 4.0]
    assert doc["probability_of_improvement"][0]["n_y"] == 3
    assert main([str(path), "--check"]) == 0
    assert not list(tmp_path.glob(".c.json*.tmp"))  # written atomically, no temp file left


@pytest.mark.parametrize("spec, message", [
    ("explore-seed2", "is not RUN/seedN"),
    ("nope/seed0", "no run 'nope'"),
    ("old/seed7", "no evaluation at"),
])
def test_bad_input_says_what_was_wrong(tmp_path, capsys, spec, message):
    path = tmp_path / "c.json"
    path.write_text(json.dumps(recompute(campaign())))
    before = path.read_text()
    assert main([str(path), spec, "--root", str(tmp_path)]) == 2
    assert message in capsys.readouterr().err
    assert path.read_text() == before  # nothing written


def test_an_eval_json_of_another_object_is_refused(tmp_path):
    ev = write_eval(tmp_path / "e.json", trained=1.0, random=0.1)
    ev.write_text(ev.read_text().replace('"cube"', '"egg"'))
    with pytest.raises(CampaignError, match="no trained result for the cube"):
        add_seed(campaign(), "new", 3, ev)


def test_parse_spec():
    assert parse_spec("lift_full20_drop/seed12") == ("lift_full20_drop", 12)
    with pytest.raises(CampaignError, match="e.g. explore/seed2"):
        parse_spec("lift/12")


def test_the_shipped_file_can_be_copied_and_rebuilt_seed_by_seed_from_its_own_values(tmp_path):
    """Dropping a seed's values and adding them back through eval.json files gives the same file."""
    doc = json.loads(SHIPPED.read_text())
    run = "explore"
    rows = [r for r in doc["rows"] if r["run"] == run]
    values = {r["policy"]: dict(zip(r["seeds"], r["metric_per_seed"])) for r in rows}
    for r in rows:
        r["seeds"], r["metric_per_seed"] = r["seeds"][:1], r["metric_per_seed"][:1]
    for seed in sorted(values["trained"])[1:]:
        ev = write_eval(tmp_path / run / f"seed{seed}" / "eval.json", values["trained"][seed], values["random"][seed])
        add_seed(doc, run, seed, ev)
    shipped = json.loads(SHIPPED.read_text())
    assert [r["metric_per_seed"] for r in doc["rows"]] == [r["metric_per_seed"] for r in shipped["rows"]]
    assert differences(shipped, doc) == []


def test_seeds_stay_in_order_whichever_comes_last(tmp_path):
    doc = campaign()
    doc["rows"][2:] = [row("old", "trained", [0, 2], [0.5, 2.5]), row("old", "random", [0, 2], [0.1, 0.2])]
    add_seed(doc, "old", 1, write_eval(tmp_path / "e.json", trained=7.0, random=0.3))
    assert doc["rows"][2]["seeds"] == [0, 1, 2] and doc["rows"][2]["metric_per_seed"] == [0.5, 7.0, 2.5]
    assert doc["rows"][3]["metric_per_seed"] == [0.1, 0.3, 0.2]
