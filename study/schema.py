"""The result schema, in one place: the files each part writes, the summary fields the
application reads back, and the labels of the forcings.

Every writer and reader in the application names a file through this module, so a file
is renamed here or nowhere; the sweep's table columns and the checks of a cached case
come from :data:`SWEEP_SUMMARY_FIELDS`. The summary itself is the engine's
(:meth:`ocp.result.OCPResult.summary`); the tests check that every field listed here is
one it writes.
"""

from __future__ import annotations

from types import MappingProxyType

__all__ = [
    "SUMMARY",
    "FAILED_SUMMARY",
    "SOLVE_TIMING",
    "SOLUTION",
    "SOLUTION_ARCS",
    "SOLUTION_DENSE",
    "LANDSCAPE",
    "CERTIFICATE",
    "COMPARISON",
    "COMPARISON_TRAJECTORIES",
    "PAPER_IMPULSES",
    "REPORT",
    "REPORT_TITLE",
    "STUDY_TIMING",
    "ROBUST",
    "ROBUST_ARCS",
    "ROBUST_SUMMARY",
    "ROBUST_TIMING",
    "ROBUST_POLICY",
    "ROBUST_FIGURE",
    "FORCING_LABELS",
    "SWEEP_SUMMARY_FIELDS",
    "SWEEP_NUMBERS",
]

# --- the solve part's folder ------------------------------------------------------------
SUMMARY = "summary.json"
"""The solve's summary: configuration, status, gains, phases, verification, certificate."""
FAILED_SUMMARY = "summary.failed.json"
"""A failed solve's summary, written beside the previous good result (which is kept)."""
SOLVE_TIMING = "solve_timing.json"
"""The solve's wall times (untracked: they change from run to run)."""
SOLUTION = "solution.csv"
"""The optimum at its nodes: t, theta, omega, r, u."""
SOLUTION_DENSE = "solution_dense.csv"
"""The optimum re-simulated on an even grid (and at every switch): t, theta, omega, r, u."""
SOLUTION_ARCS = "solution_arcs.csv"
"""The optimum's cable command as arcs: start, duration, u, a (u(t) = u + a (t - start))."""
LANDSCAPE = "landscape.csv"
"""Every optimum the search saw."""
CERTIFICATE = "certificate.csv"
"""The switching function against the control."""
COMPARISON = "comparison.csv"
"""The forcings compared on identical terms, one row each."""
COMPARISON_TRAJECTORIES = "comparison_trajectories.csv"
"""The compared forcings' trajectories, long format (forcing, t, theta, r, u)."""

# --- the whole study's folder -------------------------------------------------------------
REPORT = "REPORT.md"
"""The study's report, written by ``all`` from its parts' files."""
REPORT_TITLE = "# poe-ocp: results"
"""REPORT.md's first line: a REPORT.md that does not start with it was not written by the
study, and ``all`` refuses to overwrite it."""
STUDY_TIMING = "study_timing.json"
"""The whole study's wall time (untracked: it changes from run to run)."""

# --- the paper part's folder ------------------------------------------------------------
PAPER_IMPULSES = "impulses.csv"
"""The paper's four impulse runs (fig. 7), long format."""

# --- the robust part's folder -----------------------------------------------------------
ROBUST = "robust.csv"
"""One row per rig and law: the rig's parameters, the gain, the verification, the ratio."""
ROBUST_ARCS = "robust_arcs.csv"
"""Every cable command realised, as arcs: rig, law, start, duration, u, a."""
ROBUST_SUMMARY = "robust_summary.json"
"""Per law: median and 10th percentile of gain over the rig's own optimum."""
ROBUST_TIMING = "robust_timing.json"
"""The robustness study's wall times (untracked)."""
ROBUST_POLICY = "policy.csv"
"""The feedback law as the table a motor controller runs."""
ROBUST_FIGURE = "robust.png"
"""The distributions of gain over own optimum, per law."""

FORCING_LABELS = MappingProxyType({
    "uniform": "uniform lengthening",
    "heuristic": "heuristic (0.05, 0.95)",
    "heuristic_grid": "heuristic averaged on the OCP mesh",
    "ocp_stroke_budget": "OCP, the heuristic's stroke as budget",
    "ocp_free": "OCP, no stroke budget",
    "reverse_heuristic": "reverse heuristic (0.95, 0.05)",
    "reverse_heuristic_grid": "reverse heuristic averaged on the OCP mesh",
    "ocp_min_energy_stroke_budget": "least-energy OCP, the reverse heuristic's stroke as budget",
    "ocp_min_energy_free": "least-energy OCP, no stroke budget",
})
"""The comparison's forcings: the key in comparison.csv's ``forcing`` column -> its label
in tables, figures and the report. A damping problem (``objective.kind = "min_energy"``)
is compared with the paper's reverse heuristic (pull in near the extremes, let out near the
bottom) and least-energy optima, under the ``reverse_`` and ``ocp_min_energy_`` keys."""

SWEEP_SUMMARY_FIELDS = MappingProxyType({
    "success": bool, "status": str, "message": str, "gain": float,
    "resimulated_gain": float, "verified": bool, "pull_phase": float, "let_phase": float,
    "max_amplitude": float, "over_the_top": bool,
})
"""The summary fields a sweep keeps of each case, in sweep.csv's column order, with their
types (a cached case whose field is of another type is solved again)."""

SWEEP_NUMBERS = tuple(name for name, kind in SWEEP_SUMMARY_FIELDS.items() if kind is float)
"""The numeric fields among them (NaN where a case failed)."""
