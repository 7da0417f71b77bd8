from __future__ import annotations

import json
import math

import pytest

from crowdsim.errors import UserError
from crowdsim.sweep.store import JOURNAL, ResultStore, have_pyarrow, read_rows

FORMATS = [
    "csv",
    pytest.param("parquet", marks=pytest.mark.skipif(not have_pyarrow(), reason="no pyarrow")),
]

ROWS = [
    {"task_id": "a", "scenario": "s", "seed": 0, "status": "ok", "error": None,
     "set.crowd.radius": "0.2", "digit_0.success": True, "digit_0.min_distance": 0.1 + 0.2,
     "digit_0.time_to_goal": None, "steps": 10},
    {"task_id": "b", "scenario": "s", "seed": 1, "status": "failed",
     "error": "ValueError: boom, with | and, commas", "set.crowd.radius": "0.2"},
    {"task_id": "c", "scenario": "007", "seed": 2, "status": "ok", "error": None,
     "digit_0.success": False, "digit_0.min_distance": math.inf, "steps": 3,
     "digit_0.fde": float("nan")},
]  # fmt: skip


def _same(a: dict, b: dict) -> bool:
    for k, v in a.items():
        w = b.get(k)
        if isinstance(v, float) and math.isnan(v):
            if not (isinstance(w, float) and math.isnan(w)):
                return False
        elif v != w or type(v) is not type(w):
            return False
    return all(b[k] is None for k in b.keys() - a.keys())


@pytest.mark.parametrize("fmt", FORMATS)
def test_roundtrip_exact(tmp_path, fmt: str) -> None:
    with ResultStore(tmp_path, fmt=fmt) as store:
        for r in ROWS:
            store.append(r)
    assert (tmp_path / f"episodes.{fmt}").is_file()
    assert not (tmp_path / JOURNAL).exists()  # folded into the table
    back = {r["task_id"]: r for r in read_rows(tmp_path)}
    for r in ROWS:
        assert _same(r, back[r["task_id"]]), (r, back[r["task_id"]])
    assert ResultStore(tmp_path, write=False).finished_ids(include_failed=False) == {"a", "c"}


@pytest.mark.parametrize("fmt", FORMATS)
def test_journal_survives_a_kill(tmp_path, fmt: str) -> None:
    store = ResultStore(tmp_path, fmt=fmt)
    store.append(ROWS[0])
    store.flush()
    store.append(ROWS[2])
    # killed here: no flush, no close; the last journal line may be torn
    with open(tmp_path / JOURNAL, "a") as f:
        f.write('{"task_id": "d", "sta')
    store._journal.close()  # what the OS does for a dead process
    (tmp_path / ".sweep.lock").write_text("999999999")  # a pid that does not exist
    again = ResultStore(tmp_path)
    assert again.fmt == fmt
    assert again.finished_ids() == {"a", "c"}
    again.close()
    assert not (tmp_path / JOURNAL).exists()
    assert {r["task_id"] for r in read_rows(tmp_path)} == {"a", "c"}


def test_rows_replace_by_task_id_and_keep_order(tmp_path) -> None:
    with ResultStore(tmp_path, fmt="csv") as store:
        for r in ROWS:
            store.append(r)
        store.append({**ROWS[1], "status": "ok", "error": None})  # a retried episode
        store.flush(order=["c", "b"])
    rows = read_rows(tmp_path)
    assert [r["task_id"] for r in rows] == ["c", "b", "a"]  # other rows kept, at the end
    assert rows[1]["status"] == "ok"


def test_lock_refuses_a_second_writer(tmp_path) -> None:
    import os

    with ResultStore(tmp_path):
        (tmp_path / ".sweep.lock").write_text(str(os.getppid()))  # a live process
        with pytest.raises(UserError, match="in use by another sweep"):
            ResultStore(tmp_path)
        (tmp_path / ".sweep.lock").write_text(str(os.getpid()))


def test_bad_files_are_user_errors(tmp_path) -> None:
    (tmp_path / "f").write_text("x")
    with pytest.raises(UserError, match="not a folder"):
        ResultStore(tmp_path / "f")
    d = tmp_path / "d"
    d.mkdir()
    (d / "episodes.csv").write_text("a,b\n1,2\n")
    with pytest.raises(UserError, match="not a sweep table"):
        ResultStore(d)
    assert not (d / ".sweep.lock").exists()
    e = tmp_path / "e"
    e.mkdir()
    (e / JOURNAL).write_text("garbage\n" + json.dumps({"task_id": "x"}) + "\n")
    with pytest.raises(UserError, match="not a JSON row"):
        ResultStore(e)


def test_no_crash_sequence_loses_a_row(tmp_path) -> None:
    """Torn line, restart, one more row, second crash: the new row stays a row of its own."""
    store = ResultStore(tmp_path, fmt="csv")
    store.append(ROWS[0])
    with open(tmp_path / JOURNAL, "a") as f:
        f.write('{"task_id": "b", "sta')  # first crash in the middle of a write
    store._journal.close()
    (tmp_path / ".sweep.lock").write_text("999999999")
    again = ResultStore(tmp_path, fmt="csv")
    again.append(ROWS[2])  # the next episode, then a second crash (no flush, no close)
    again._journal.close()
    (tmp_path / ".sweep.lock").write_text("999999999")
    lines = (tmp_path / JOURNAL).read_text().splitlines()
    assert lines[1] == '{"task_id": "b", "sta' and json.loads(lines[2])["task_id"] == "c"
    third = ResultStore(tmp_path, fmt="csv")
    assert third.finished_ids() == {"a", "c"}  # b reruns; a and c are kept
    third.close()


def test_a_row_glued_onto_a_torn_one_by_older_versions_is_recovered(tmp_path) -> None:
    row = json.dumps({"task_id": "c", "status": "ok", "metrics": {"x": 1}})
    (tmp_path / JOURNAL).write_text(
        json.dumps({"task_id": "a"}) + "\n" + '{"task_id": "b", "m": {"s' + row + "\n"
    )
    store = ResultStore(tmp_path, fmt="csv")
    assert store.finished_ids() == {"a", "c"}
    store.close()
