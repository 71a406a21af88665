"""Every number README.md and docs/ state about a result agrees with the file under
results/ that holds it, to the digits the text gives.

Each claim is a pattern in a document and, per number it captures, the value read from
results/. A claim whose sentence is gone fails too, so that a number cannot drift out of
the text unnoticed: rewrite the claim here when the sentence is rewritten.
"""

import csv
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def poe_answer(forcing: str, column: str) -> float:
    with open(RESULTS / "poe" / "poe_answers.csv", newline="") as handle:
        rows = {row["forcing"]: row for row in csv.DictReader(handle)}
    return float(rows[forcing][column])


def poe_summary_answer(forcing: str, key: str) -> float:
    summary = json.loads((RESULTS / "poe" / "poe_summary.json").read_text())
    return float(summary["answers"][forcing][key])


def solve_summary(key: str) -> float:
    return float(json.loads((RESULTS / "solve" / "summary.json").read_text())[key])


def reported_landscape_gain() -> float:
    with open(RESULTS / "solve" / "landscape.csv", newline="") as handle:
        return next(float(row["final_gain"]) for row in csv.DictReader(handle)
                    if row["reported"] == "True")


AT_PRISONER = "amplitude_at_prisoner_rad"
CLAIMS = [
    # (document, pattern with one group per number, the values from results/, scale)
    ("README.md",
     r"Default answers at the prisoner: ([\d.]+) rad \(uniform\), ([\d.]+) rad \(heuristic\)"
     r" and ([\d.]+) rad \(optimum\)",
     lambda: [poe_answer(f, AT_PRISONER) for f in ("uniform", "heuristic", "optimal")], 1),
    ("README.md",
     r"with a release above ([\d.]+) rad the heuristic",
     lambda: [poe_summary_answer("heuristic", "slowflow_critical_release_angle_rad")], 1),
    ("docs/MODEL.md",
     r"the exact switches give ([\d.]+) against ([\d.]+) on\s+the 400-interval mesh",
     lambda: [solve_summary("resimulated_gain"), solve_summary("gain_mesh")], 1),
    ("docs/MODEL.md",
     r"solved once by collocation on 400 intervals it reaches ([\d.]+)",
     lambda: [reported_landscape_gain()], 1),
    ("docs/MODEL.md",
     r"differs from the\s+direct run by up to (\d+) %",
     lambda: [poe_answer("optimal", "slowflow_max_relative_error")], 100),
    ("docs/MODEL.md",
     r"at the prisoner it gives ([\d.]+) rad\s+where the direct run gives ([\d.]+) rad",
     lambda: [poe_answer("optimal", "slowflow_amplitude_at_prisoner_rad"),
              poe_answer("optimal", AT_PRISONER)], 1),
]


def agrees(stated: str, value: float) -> bool:
    """``value`` rounds to ``stated`` at the digits ``stated`` gives (half a unit in its last
    place, and a hair more for the binary representation of the halfway case)."""
    decimals = len(stated.split(".")[1]) if "." in stated else 0
    return abs(float(stated) - value) <= 0.5 * 10.0 ** -decimals * (1 + 1e-9)


@pytest.mark.parametrize("document, pattern, actual, scale", CLAIMS,
                         ids=[f"{c[0]}:{c[1][:40]}" for c in CLAIMS])
def test_stated_numbers_match_results(document, pattern, actual, scale):
    text = " ".join((ROOT / document).read_text().split())  # lines unwrapped
    found = re.search(pattern, text)
    assert found, f"{document} no longer states: {pattern}"
    values = [scale * v for v in actual()]
    wrong = [(s, v) for s, v in zip(found.groups(), values, strict=True) if not agrees(s, v)]
    assert not wrong, f"{document} states {wrong} (stated, results/)"


def test_agreement_is_to_the_stated_digits():
    assert agrees("1.57", 1.5658) and agrees("0.0089", 0.008891)
    assert not agrees("1.74", 1.5658) and not agrees("1.566", 1.5671)
