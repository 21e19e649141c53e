"""Transition datasets, value by value: rows, chunks, metadata, merging, and every error message.

The rows here are hand-made (small, exact); the pipeline tests (test_fm_pipeline.py) cover real
collection. Written against the survivors of a mutation run (docs/testing.md).
"""

import json

import pytest
import torch
from tensordict import TensorDict

from torchhand import keys
from torchhand.data import FIELDS, TransitionWriter, chunk_dirs, load_transitions, read_meta, transitions_from_batch
from torchhand.data.transitions import FORMAT, FORMAT_VERSION, OBJECTS, size_on_disk

LAYOUT = [("touch", 2), ("object_pose", 1)]


def rows(n, start=0, object_id=0, task_id=0, dtype=torch.float32):
    """``n`` rows whose entries count up from ``start``: every row is told apart by its values."""
    i = torch.arange(start, start + n)
    return TensorDict({
        keys.STATE: torch.stack([i, i + 0.5, i + 0.25], -1).to(dtype),
        keys.ACTION: i[:, None].expand(n, 3).to(dtype), keys.POLICY_ACTION: -i[:, None].expand(n, 3).to(dtype),
        keys.NEXT_TOUCH: (i + 1)[:, None].expand(n, 2).to(dtype), keys.NEXT_POSE: (i + 1)[:, None].expand(n, 7).to(dtype),
        keys.DONE: i % 5 == 4, keys.OBJECT_ID: torch.full((n,), object_id, dtype=torch.int8),
        keys.TASK_ID: torch.full((n,), task_id, dtype=torch.int8), keys.STEP_COUNT: (i % 5).to(torch.int16),
    }, batch_size=[n])


def batch(n=4, with_applied=True):
    """A collector-like batch [2 hands, n steps] with the named observations of LAYOUT."""
    t = torch.arange(2 * n, dtype=torch.float32).reshape(2, n)
    nxt = {keys.TOUCH: torch.stack([t + 1, t + 1], -1), keys.OBJECT_POSE: (t + 1)[..., None].expand(2, n, 7),
           keys.DONE: torch.zeros(2, n, 1, dtype=torch.bool)}
    if with_applied:
        nxt[keys.APPLIED_ACTION] = t[..., None].expand(2, n, 20) / 100
    return TensorDict({keys.TOUCH: torch.stack([t, t], -1), keys.OBJECT_POSE: t[..., None].expand(2, n, 7)[..., :1].clone(),
                       keys.ACTION: t[..., None].expand(2, n, 7), keys.STEP_COUNT: t.long()[..., None],
                       "next": TensorDict(nxt, [2, n])}, batch_size=[2, n])


def test_rows_from_a_batch():
    b = batch()
    out = transitions_from_batch(b, [("touch", 2), ("object_pose", 1)], object="pen")
    assert out.shape == (8,)
    torch.testing.assert_close(out[keys.STATE], torch.cat([b[keys.TOUCH], b[keys.OBJECT_POSE]], -1).reshape(8, 3))
    torch.testing.assert_close(out[keys.ACTION], b["next", keys.APPLIED_ACTION].reshape(8, 20))
    torch.testing.assert_close(out[keys.POLICY_ACTION], b[keys.ACTION].reshape(8, 7))
    assert (out[keys.OBJECT_ID] == OBJECTS.index("pen")).all() and (out[keys.TASK_ID] == 0).all()  # task_id defaults to 0
    assert {k: out[k].dtype for k in (keys.OBJECT_ID, keys.TASK_ID, keys.STEP_COUNT)} == {
        keys.OBJECT_ID: torch.int8, keys.TASK_ID: torch.int8, keys.STEP_COUNT: torch.int16}
    assert (transitions_from_batch(b, LAYOUT, object="egg", task_id=2)[keys.TASK_ID] == 2).all()


def test_rows_from_a_batch_errors():
    with pytest.raises(ValueError, match="unknown object 'ball'; choose one of: cube, egg, pen"):
        transitions_from_batch(batch(), LAYOUT, object="ball")
    with pytest.raises(KeyError, match=r"the batch lacks \['joint_pos'\]: record from an env built by torchhand.make_env"):
        transitions_from_batch(batch(), [("touch", 2), ("joint_pos", 24)], object="cube")
    with pytest.raises(KeyError, match=r"the batch lacks \[\('next', 'applied_action'\)\]"):
        transitions_from_batch(batch(with_applied=False), LAYOUT, object="cube")


def test_chunks_metadata_and_bytes(tmp_path):
    path = tmp_path / "a" / "b"  # nested, not there yet
    with TransitionWriter(path, LAYOUT, tasks=["lift"], chunk_size=4, info={"seed": 3}) as w:
        w.add(rows(4))
        assert len(chunk_dirs(path)) == 1 and w.num_transitions == 4  # a full chunk is written at once
        w.add(rows(3, start=4, object_id=2))
        w.add(rows(3, start=7, object_id=2))
        assert len(chunk_dirs(path)) == 2 and w.num_transitions == 10  # 8 written, 2 buffered
    meta = read_meta(path)
    assert meta["format"] == FORMAT and meta["version"] == FORMAT_VERSION and meta["objects"] == OBJECTS
    assert meta["layout"] == [list(x) for x in LAYOUT] and meta["state_dim"] == 3 and meta["tasks"] == ["lift"]
    assert meta["chunks"] == [["chunk_000000", 4], ["chunk_000001", 4], ["chunk_000002", 2]]
    assert meta["num_chunks"] == 3 and meta["num_transitions"] == 10
    assert meta["transitions_per_object"] == {"cube": 4, "pen": 6} and meta["info"] == {"seed": 3}
    on_disk = sum(f.stat().st_size for c in chunk_dirs(path) for f in c.iterdir())
    assert meta["bytes_on_disk"] == on_disk == size_on_disk(path) > 0
    data, loaded = load_transitions(path)
    torch.testing.assert_close(data[keys.STATE][:, 0], torch.arange(10, dtype=torch.float32))  # in order, each once
    assert {k: data[k].dtype for k in FIELDS} == FIELDS
    assert loaded["num_transitions"] == 10 and loaded["paths"] == [str(path.resolve())]
    assert load_transitions(path, max_transitions=3)[1]["num_transitions"] == 3


def test_rows_are_stored_in_the_dataset_dtypes(tmp_path):
    with TransitionWriter(tmp_path, LAYOUT, tasks=["lift"], chunk_size=2) as w:
        w.add(rows(2, dtype=torch.float64))
    stored = TensorDict.load_memmap(chunk_dirs(tmp_path)[0])
    assert {k: stored[k].dtype for k in FIELDS} == FIELDS


def test_one_row_chunks_and_one_chunk_datasets(tmp_path):
    with TransitionWriter(tmp_path / "ones", LAYOUT, tasks=["lift"], chunk_size=1) as w:
        w.add(rows(2))
    assert read_meta(tmp_path / "ones")["chunks"] == [["chunk_000000", 1], ["chunk_000001", 1]]
    with TransitionWriter(tmp_path / "single", LAYOUT, tasks=["lift"], chunk_size=8) as w:
        w.add(rows(5))
    data, _ = load_transitions(tmp_path / "single")
    torch.testing.assert_close(data[keys.NEXT_TOUCH][:, 0], torch.arange(1, 6, dtype=torch.float32))
    with pytest.raises(ValueError, match="chunk_size=0 must be >= 1"):
        TransitionWriter(tmp_path / "zero", LAYOUT, tasks=["lift"], chunk_size=0)


def test_add_refuses_bad_rows(tmp_path):
    w = TransitionWriter(tmp_path, LAYOUT, tasks=["lift"], chunk_size=4)
    with pytest.raises(KeyError, match=r"rows lack \['done', 'next_pose'\]; build them with transitions_from_batch"):
        w.add(rows(2).exclude(keys.DONE, keys.NEXT_POSE))
    wide = rows(2)
    wide[keys.STATE] = torch.zeros(2, 5)
    with pytest.raises(ValueError, match="rows have a 5-D state; this dataset's is 3-D"):
        w.add(wide)


def test_incomplete_chunks_are_ignored_and_a_killed_writers_temp_is_replaced(tmp_path):
    with TransitionWriter(tmp_path, LAYOUT, tasks=["lift"], chunk_size=2) as w:
        w.add(rows(2))
    (tmp_path / "chunk_000009").mkdir()  # a directory without its meta.json: not a complete chunk
    (tmp_path / ".tmp_chunk_000001").mkdir()  # what a writer killed mid-chunk leaves
    (tmp_path / ".tmp_chunk_000001" / "junk").write_text("x")
    assert [c.name for c in chunk_dirs(tmp_path)] == ["chunk_000000"]
    with TransitionWriter(tmp_path, LAYOUT, tasks=["lift"], chunk_size=2) as w:  # reopened: appends
        w.add(rows(2, start=2))
    assert [c.name for c in chunk_dirs(tmp_path)] == ["chunk_000000", "chunk_000001"]
    assert load_transitions(tmp_path)[0].shape == (4,) and not (tmp_path / ".tmp_chunk_000001").exists()


def test_datasets_merge_and_remap_their_task_ids(tmp_path):
    with TransitionWriter(tmp_path / "a", LAYOUT, tasks=["explore", "lift"], chunk_size=8) as w:
        w.add(rows(2, task_id=1))  # lift
    with TransitionWriter(tmp_path / "b", LAYOUT, tasks=["rotate", "lift"], chunk_size=8) as w:
        w.add(rows(2, task_id=0))  # rotate
        w.add(rows(1, task_id=1))  # lift
    with TransitionWriter(tmp_path / "c", LAYOUT, tasks=["stabilize"], chunk_size=8) as w:
        w.add(rows(1, task_id=0))
    data, meta = load_transitions([tmp_path / "a", tmp_path / "b", tmp_path / "c"])
    assert meta["tasks"] == ["explore", "lift", "rotate", "stabilize"]
    assert data[keys.TASK_ID].tolist() == [1, 1, 2, 2, 1, 3]
    assert meta["paths"] == [str((tmp_path / n).resolve()) for n in "abc"] and meta["num_transitions"] == 6


def test_dataset_errors(tmp_path):
    with pytest.raises(ValueError, match=r"no dataset given: pass dataset=PATH \(or a list of paths\)"):
        load_transitions([])
    with TransitionWriter(tmp_path / "a", LAYOUT, tasks=["lift"], chunk_size=8) as w:
        w.add(rows(1))
    with TransitionWriter(tmp_path / "b", [("touch", 3)], tasks=["lift"], chunk_size=8) as w:
        pass
    with pytest.raises(ValueError, match=r"b has state layout \[\['touch', 3\]\], .*a has \[\['touch', 2\], \['object_pose', 1\]\]; combine"):
        load_transitions([tmp_path / "a", tmp_path / "b"])
    with pytest.raises(ValueError, match=r"b holds no complete chunk yet; collect more transitions \(chunks hold \[\]\)"):
        load_transitions(tmp_path / "b")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "meta.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"meta.json is corrupted \(.*\); its chunks may still be readable, re-run recipes.collect"):
        read_meta(tmp_path / "bad")
    (tmp_path / "bad" / "meta.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match=r"is not a torchhand transition dataset \(format 'other'\)"):
        read_meta(tmp_path / "bad")
