"""Trade-off figures of a sweep, drawn from sweep.csv only (no physics in here).

One figure per varied key: the re-simulated gain E(T)/E(0) against that key, one line
per combination of the other varied keys. Cases that failed are not joined into the
lines; they are marked by a red x on the axis at their value and counted in the title.
An infinite value (``limits.stroke = inf``: no budget) is drawn at the right, labelled ∞.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import matplotlib.pyplot as plt
import pandas as pd

__all__ = ["tradeoff_figures", "tradeoff_figure", "axis_label", "UNITS"]

UNITS = MappingProxyType({
    "pendulum.g": "m/s²", "pendulum.length": "m", "pendulum.theta": "rad",
    "pendulum.omega": "rad/s", "limits.pull_speed": "m/s", "limits.let_speed": "m/s",
    "limits.min_descent_rate": "m/s", "limits.max_descent_rate": "m/s",
    "limits.min_length": "m", "limits.max_length": "m", "limits.stroke": "m",
    "horizon.duration": "s", "method.scheme": "", "method.degree": "",
    "method.intervals": "",
})
"""Unit of each configuration key ("" for the method's dimensionless settings)."""

INF_OFFSET = 0.25
"""Where ∞ is drawn: this fraction of the finite values' span right of the largest."""

FAILED_MARK_Y = 0.02
"""Height of the failed-case marks, as a fraction of the axes."""


def axis_label(key: str) -> str:
    """``key (unit)``, or the bare key for a dimensionless one."""
    unit = UNITS.get(key, "")
    return f"{key} ({unit})" if unit else key


def _value_text(value) -> str:
    """A swept value as a tick label: ``%g``, ∞ for an infinite one."""
    if isinstance(value, float):
        return "∞" if math.isinf(value) else f"{value:g}"
    return str(value)


def _legend_text(keys: list[str], values: tuple) -> str:
    return ", ".join(f"{k} = {_value_text(v)} {UNITS.get(k, '')}".strip()
                     for k, v in zip(keys, values, strict=True))


def _positions(values: pd.Series) -> dict:
    """x position of each distinct value: itself if finite, ∞ beyond the largest, and
    0, 1, 2, ... in order of appearance for text values."""
    distinct = list(dict.fromkeys(values))
    if not pd.api.types.is_numeric_dtype(values):
        return {value: float(i) for i, value in enumerate(distinct)}
    finite = sorted(v for v in distinct if math.isfinite(v))
    span = (finite[-1] - finite[0]) if len(finite) > 1 else 1.0
    beyond = (finite[-1] if finite else 0.0) + INF_OFFSET * (span or 1.0)
    return {v: (float(v) if math.isfinite(v) else beyond) for v in distinct}


def tradeoff_figure(results: pd.DataFrame, key: str, others: list[str]):
    """Gain against ``key``, one line per combination of ``others`` (sweep.csv columns).

    Parameters
    ----------
    results : DataFrame
        sweep.csv: the varied keys, ``success`` and ``resimulated_gain`` at least.
    key : str
        The varied key on the x axis.
    others : list of str
        The other varied keys.
    """
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    where = _positions(results[key])
    groups = results.groupby(others, sort=False) if others else [((), results)]
    for values, group in groups:
        values = values if isinstance(values, tuple) else (values,)
        good = group[group.success.astype(bool)]
        good = good.assign(x=good[key].map(where)).sort_values("x")
        ax.plot(good.x, good.resimulated_gain, marker="o", lw=1.2,
                label=_legend_text(others, values) or None)
    failed = results[~results.success.astype(bool)]
    ax.plot(failed[key].map(where), [FAILED_MARK_Y] * len(failed), "x", color="tab:red", ms=8,
            transform=ax.get_xaxis_transform(), label="failed case" if len(failed) else None)
    ticks = sorted(where.items(), key=lambda item: item[1])
    ax.set_xticks([x for _, x in ticks], [_value_text(v) for v, _ in ticks])
    ax.set_xlabel(axis_label(key))
    ax.set_ylabel("E(T)/E(0), re-simulated (ratio)")
    note = f"; {len(failed)} of {len(results)} cases failed" if len(failed) else ""
    ax.set_title(f"Gain against {key}{note}", fontsize=11)
    if others or len(failed):
        ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def tradeoff_figures(results: pd.DataFrame, keys: list[str]) -> dict:
    """One :func:`tradeoff_figure` per varied key (key -> Figure)."""
    return {key: tradeoff_figure(results, key, [k for k in keys if k != key]) for key in keys}
