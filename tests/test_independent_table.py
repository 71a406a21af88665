"""The independent benchmark's bookkeeping (benchmarks/bench_independent.py): its CSVs keep
their history when a row brings new columns, and the table takes the best feasible search
and says where the search gives no reference."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from benchmarks import bench_independent as bench


def _read(path: Path) -> list[dict]:
    with path.open() as fh:
        return list(csv.DictReader(fh))


def test_a_row_with_new_columns_widens_the_header_and_keeps_the_old_rows(tmp_path: Path):
    path = tmp_path / "runs.csv"
    bench.append_row(path, {"problem": "p01", "reported": "1.6"})
    bench.append_row(path, {"problem": "p01", "reported": "1.7", "commit": "abc"})
    rows = _read(path)
    assert [r["reported"] for r in rows] == ["1.6", "1.7"]
    assert rows[0]["commit"] == "" and rows[1]["commit"] == "abc"


def test_the_reference_is_the_best_feasible_search():
    rows = [{"independent": "9.06", "feasible": "True"},
            {"independent": "9.50", "feasible": "False"},
            {"independent": "nan", "feasible": "True"},
            {"independent": "8.93", "feasible": "True"}]
    assert bench._best_search(rows)["independent"] == "9.06"
    assert bench._best_search(rows[1:2])["independent"] == "9.50"  # none feasible: the last


@pytest.mark.parametrize(("gap", "verified", "word"), [
    (0.0, "True", ""), (-0.4, "True", ""), (-0.6, "True", "misses"),
    (0.6, "True", "search missed"), (0.0, "False", "not verified")])
def test_the_note_names_a_miss_on_either_side(gap, verified, word):
    note = bench._note(gap, {"verified": verified})
    assert (word in note) if word else note == ""


def test_held_out_cases_are_new_family_members_and_unknown_names_are_refused():
    assert [c.name for c in bench.held_out_cases()] == [f"p{n}" for n in range(13, 19)]
    assert {c.name for c in bench.cases()}.isdisjoint(c.name for c in bench.held_out_cases())
    with pytest.raises(SystemExit, match="unknown case"):
        bench.named_cases(["p99"])


def test_cross_check_of_a_held_cable_conserves_the_energy():
    from types import SimpleNamespace

    case = bench.cases()[0]
    held = SimpleNamespace(t=[0.0, 20.0, case.duration], u=[0.0, 0.0])
    check = bench.cross_check(case, held)
    assert check.feasible and check.gain == pytest.approx(1.0, abs=1e-8)
    let_fast = SimpleNamespace(t=[0.0, 1.0, case.duration], u=[0.9, 0.0])  # let 0.8 m/s
    assert "speed" in bench.cross_check(case, let_fast).reason
