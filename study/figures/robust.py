"""Figure of the robustness study: each law's gain over each rig's own optimum, and every
rig's gain. It reads robust.csv's frame and computes no physics."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["robust_figure"]

_COLOURS = {"open_loop": "tab:grey", "feedback": "tab:red", "heuristic": "tab:blue",
            "reoptimised": "tab:green"}


def robust_figure(frame: pd.DataFrame, caption: str) -> Figure:
    """Left: gain / the rig's own optimum on the re-optimised subset, per law (box and
    points). Right: the gain on every rig, per law (log scale)."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    reference = frame[frame.law == "reoptimised"].set_index("rig")["reference_gain"]
    laws = [law for law in _COLOURS if law in set(frame.law)]
    for i, law in enumerate(laws):
        rows = frame[(frame.law == law) & frame.rig.isin(reference.index)]
        ratio = rows["gain"].to_numpy() / reference.loc[rows["rig"]].to_numpy()
        every = frame[frame.law == law]["gain"].to_numpy()
        for ax, values in ((left, ratio), (right, every)):
            if values.size == 0:
                continue
            ax.boxplot(values, positions=[i], widths=0.5, showfliers=False)
            jitter = np.linspace(-0.15, 0.15, values.size)
            ax.plot(i + jitter, values, ".", color=_COLOURS[law], alpha=0.6, ms=4)
    for ax in (left, right):
        ax.set_xticks(range(len(laws)), laws)
    left.axhline(1.0, color="0.5", lw=0.8)
    left.axhline(0.9, color="tab:red", lw=0.6, ls="--")
    left.axhline(0.75, color="tab:red", lw=0.6, ls=":")
    left.set_ylabel("gain / the rig's own optimum")
    left.set_title("re-optimised subset (each rig's own optimum, losses included)")
    right.set_yscale("log")
    right.set_ylabel("E(T)/E(0)")
    right.set_title("every rig (damping and drag included)")
    figure.suptitle("A law designed on the model, played on rigs that are not the model")
    figure.text(0.01, 0.005, caption, fontsize=7, ha="left", va="bottom", color="0.3",
                wrap=True)
    figure.tight_layout(rect=(0, 0.05, 1, 1))
    return figure
