"""Atomic writes (``torchhand.atomic``): a crash leaves the old file or the new one, and two
processes merging into one evaluation file keep both entries."""

import json
import multiprocessing

import pytest

from torchhand.atomic import open_atomic
from torchhand.training.evaluate import write_eval

ENTRY = {"trained": {"metric": {"mean": 1.0}}, "random": {"metric": {"mean": 0.0}}}


def _merge_many(path, prefix, times, barrier):
    barrier.wait()  # both imported and ready: the writes overlap (spawning alone takes seconds)
    for i in range(times):  # an object of its own each time: a lost update loses one for good
        write_eval(path, f"{prefix}{i}", ENTRY)


def test_two_processes_merging_into_one_eval_json_keep_both_objects(tmp_path):
    """Two ``recipes.evaluate`` runs on other objects of one run write its eval.json at once: each
    read-modify-write holds the file's lock, so neither overwrites the other's object with the
    file it read before (without the lock some of the 80 went missing), and no temp file is left."""
    path = tmp_path / "eval.json"
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(2)
    workers = [context.Process(target=_merge_many, args=(path, prefix, 40, barrier)) for prefix in ("egg", "pen")]
    for w in workers:
        w.start()
    for w in workers:
        w.join(timeout=120)
        assert w.exitcode == 0
    results = json.loads(path.read_text())["results"]
    assert sorted(results) == sorted(f"{prefix}{i}" for prefix in ("egg", "pen") for i in range(40))
    assert not list(tmp_path.glob(".*.tmp"))


def test_an_error_while_writing_leaves_the_old_file_and_no_temp_file(tmp_path):
    path = tmp_path / "table.json"
    path.write_text("old")
    with pytest.raises(RuntimeError), open_atomic(path) as f:
        f.write("half of the new")
        raise RuntimeError("killed mid-write")
    assert path.read_text() == "old" and not list(tmp_path.glob(".*.tmp"))
