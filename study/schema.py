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
    "LANDSCAPE",
    "CERTIFICATE",
    "COMPARISON",
    "COMPARISON_TRAJECTORIES",
    "PAPER_IMPULSES",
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
SOLUTION_ARCS = "solution_arcs.csv"
"""The optimum's cable command as arcs: start, duration, u."""
LANDSCAPE = "landscape.csv"
"""Every optimum the search saw."""
CERTIFICATE = "certificate.csv"
"""The switching function against the control."""
COMPARISON = "comparison.csv"
"""The forcings compared on identical terms, one row each."""
COMPARISON_TRAJECTORIES = "comparison_trajectories.csv"
"""The compared forcings' trajectories, long format (forcing, t, theta, r, u)."""

# --- the paper part's folder ------------------------------------------------------------
PAPER_IMPULSES = "impulses.csv"
"""The paper's four impulse runs (fig. 7), long format."""

FORCING_LABELS = MappingProxyType({
    "uniform": "uniform lengthening",
    "heuristic": "heuristic (0.05, 0.95)",
    "heuristic_grid": "heuristic averaged on the OCP mesh",
    "ocp_stroke_budget": "OCP, the heuristic's stroke as budget",
    "ocp_free": "OCP, no stroke budget",
})
"""The comparison's forcings: the key in comparison.csv's ``forcing`` column -> its label
in tables, figures and the report."""

SWEEP_SUMMARY_FIELDS = MappingProxyType({
    "success": bool, "status": str, "message": str, "gain": float,
    "resimulated_gain": float, "verified": bool, "pull_phase": float, "let_phase": float,
    "max_amplitude": float, "over_the_top": bool,
})
"""The summary fields a sweep keeps of each case, in sweep.csv's column order, with their
types (a cached case whose field is of another type is solved again)."""

SWEEP_NUMBERS = tuple(name for name, kind in SWEEP_SUMMARY_FIELDS.items() if kind is float)
"""The numeric fields among them (NaN where a case failed)."""
