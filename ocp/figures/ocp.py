"""Figures of the optimal-forcing results (reading DataFrames only)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

__all__ = ["solution_figure", "comparison_figure"]

STYLE = {
    "uniform": ("uniform lengthening", "0.5", "-"),
    "heuristic": ("heuristic (0.05, 0.95)", "tab:orange", "-"),
    "heuristic_grid": ("heuristic on the OCP mesh", "tab:orange", ":"),
    "ocp_stroke_budget": ("OCP, heuristic's stroke budget", "tab:blue", "-"),
    "ocp_free": ("OCP, no stroke budget", "tab:red", "-"),
}


def _setup_text(summary: dict) -> str:
    c = summary["config"]
    p, lim = c["pendulum"], c["limits"]
    return (f"θ(0) = {p['theta']:g} rad, ω(0) = {p['omega']:g} rad/s, r(0) = {p['length']:g} m, "
            f"{-lim['pull_speed']:g} ≤ u ≤ {lim['let_speed']:g} m/s, "
            f"T = {c['horizon']['duration']:g} s, {summary['intervals']} intervals, "
            f"{summary['scheme']} degree {summary['degree']}")


def solution_figure(solution: pd.DataFrame, summary: dict):
    """θ, r and u of one optimum (columns t, theta, omega, r, u of solution.csv)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    axes[0].plot(solution.t, solution.theta, color="tab:blue")
    axes[0].set_ylabel("θ (rad)")
    axes[1].plot(solution.t, solution.r, color="tab:green")
    axes[1].set_ylabel("r (m)")
    axes[2].step(solution.t, solution.u, where="post", color="tab:red")
    axes[2].set_ylabel("u = r' (m/s)")
    axes[2].set_xlabel("t (s)")
    status = "verified" if summary["verified"] else "NOT verified"
    fig.suptitle(f"Optimal forcing: E(T)/E(0) = {summary['resimulated_gain']:.4g} "
                 f"(re-simulated, {status}); pull phase {summary['pull_phase']:.2f}, "
                 f"let phase {summary['let_phase']:.2f}", fontsize=11)
    axes[0].set_title(_setup_text(summary), fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def comparison_figure(trajectories: pd.DataFrame, table: pd.DataFrame, summary: dict):
    """θ, r and u against time for every forcing of the comparison (long-format table)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True)
    gains = dict(zip(table.forcing, table.gain, strict=True))
    for forcing, curve in trajectories.groupby("forcing", sort=False):
        label, color, line = STYLE.get(forcing, (forcing, None, "-"))
        label = f"{label}: E(T)/E(0) = {gains[forcing]:.3g}"
        axes[0].plot(curve.t, curve.theta, color=color, ls=line, lw=1, label=label)
        axes[1].plot(curve.t, curve.r, color=color, ls=line, lw=1)
        axes[2].step(curve.t, curve.u, where="post", color=color, ls=line, lw=0.8)
    axes[0].set_ylabel("θ (rad)")
    axes[1].set_ylabel("r (m)")
    axes[2].set_ylabel("u = r' (m/s)")
    axes[2].set_xlabel("t (s)")
    axes[0].legend(fontsize=7, loc="upper left", ncol=2)
    descent = table.descent_m.iloc[0]
    budget = table.loc[table.forcing == "heuristic", "stroke_m"].iloc[0]
    fig.suptitle(f"Forcings on identical terms: descent {descent:.3g} m, "
                 f"stroke budget {budget:.3g} m for the budgeted OCP", fontsize=11)
    axes[0].set_title(_setup_text(summary), fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
