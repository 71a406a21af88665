"""``run_ocp.py mathieu``: the stability charts, small-angle and at finite amplitude
(docs/MODEL.md §4).

Parses, calls :mod:`models.charts` and writes into ``--out``:

- ``mathieu_chart.csv``: ``q, a, trace, stable`` (canonical Mathieu, full grid);
- ``hill_chart.csv``: ``omega_ratio, epsilon, trace, stable`` (exact Hill, full grid);
- ``tongue_boundaries.csv``: long format ``chart, source, tongue, side, q, a,
  omega_ratio, epsilon`` (NaN where a coordinate does not apply);
- ``forcings_placed.csv`` (with ``--forcings``): the forcings with their first-order
  ``a, q`` and the exact Hill ``trace, stable, growth_per_period`` at their point, and,
  when the forcings carry ``swing_ratio``, the same at ``Omega/omega(A)``;
- ``hill_zoom_chart.csv`` (with ``--forcings``): the Hill chart on a finer grid around
  the forcings (same columns as ``hill_chart.csv``);
- ``finite_amplitude_chart.csv`` (unless ``--amplitudes none``): ``amplitude,
  omega_ratio, epsilon, growth``, the energy gain per modulation period at the best locked
  phase of a swing of that amplitude (NaN: no phase locks), and
  ``finite_amplitude_backbone.csv``, the measured tongue centre against 2 omega(A)/omega0;
- ``forcings.csv`` (with ``--forcings``): the forcings as read, so that the folder holds
  its own input;
- ``mathieu_chart.png``, ``hill_chart.png``, ``hill_chart_forcings.png`` (with
  ``--forcings``), ``finite_amplitude_chart.png``, ``mathieu_config.json`` (ranges,
  resolution, g, L, omega0, checks) and ``mathieu_timing.json`` (the wall times).

Every option is checked, and the forcings read, before any work (:func:`check`); the folder
is written whole and swapped in (:mod:`study.folders`).
"""

from __future__ import annotations

import argparse
import logging
import math
import time

import pandas as pd

from models import charts
from models.checks import (
    InputError,
    check_finite,
    check_int_range,
    check_memory,
    check_nonnegative,
    check_positive,
)
from models.dynamics import G
from models.linear import constant_length_model, natural_frequency
from study.commands import announce_compile, command_parser
from study.folders import ResultFolder, check_out_dir
from study.io import save_figure, split_timings, write_csv, write_json

__all__ = ["add_parser", "check", "run", "read_forcings", "DEFAULT_AMPLITUDES"]

SIGNATURE = ("mathieu_config.json",)
BYTES_PER_POINT = 400
"""Memory per point of a resolution^2 chart, bytes: 121 measured (tracemalloc, peak of
the Mathieu and Hill charts at resolution 200), with room for the zoom and the tables."""
BYTES_PER_AMPLITUDE_POINT = 20_000
"""Memory per point of the finite-amplitude grid, bytes: 15 000 measured (tracemalloc, peak
of models.charts.finite_amplitude_chart on 141 x 31 and 200 x 60 grids, two amplitudes;
the amplitudes are computed one at a time)."""

_LOG = logging.getLogger(__name__)
DEFAULT_AMPLITUDES = "0.2,0.5,1,1.5"
"""Swing amplitudes (rad) of the finite-amplitude chart by default."""
_OPTIONAL_FORCING_COLUMNS = ("amplitude", "swing_ratio", "measured_swing_ratio")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``mathieu`` and its options."""
    p = command_parser(
        subparsers, "mathieu",
        "Floquet stability charts of the canonical Mathieu equation and of the "
        "pendulum with r = L(1 + eps cos Omega t), tongue boundaries, studied forcings, and "
        "the tongues of the exact pendulum at finite swing amplitudes.")
    p.add_argument("--resolution", type=int, default=200, help="grid points per axis (2 to 4000)")
    p.add_argument("--forcings", default=None,
                   help="CSV with label, omega_ratio, epsilon [, amplitude, swing_ratio, "
                   "measured_swing_ratio]")
    p.add_argument("--q-max", type=float, default=10.0, help="Mathieu chart: q in [0, q_max]")
    p.add_argument("--a-range", type=float, nargs=2, default=(-15.0, 30.0),
                   metavar=("A_MIN", "A_MAX"), help="Mathieu chart: range of a")
    p.add_argument("--omega-range", type=float, nargs=2, default=(0.35, 4.5),
                   metavar=("MIN", "MAX"), help="Hill chart: range of Omega/omega0 (> 0)")
    p.add_argument("--epsilon-max", type=float, default=0.6,
                   help="Hill chart: epsilon in [0, eps_max], eps_max < 1")
    p.add_argument("--tongues", type=int, default=5, help="tongues traced (n = 1..N)")
    p.add_argument("--length", type=float, default=10.0, help="L, m (sets omega0 = sqrt(g/L))")
    p.add_argument("--g", type=float, default=G, help="gravity, m/s^2")
    p.add_argument("--amplitudes", default=DEFAULT_AMPLITUDES,
                   help="finite-amplitude chart: swing amplitudes, rad, comma-separated, in "
                   "(0, pi); 'none' skips it")
    p.add_argument("--amplitude-grid", type=int, nargs=2, default=(141, 31),
                   metavar=("N_OMEGA", "N_EPS"),
                   help="finite-amplitude chart: grid points along Omega/omega0 and epsilon")
    p.add_argument("--amplitude-omega-range", type=float, nargs=2, default=(1.2, 2.6),
                   metavar=("MIN", "MAX"), help="finite-amplitude chart: Omega/omega0 range")
    p.add_argument("--amplitude-epsilon-max", type=float, default=0.3,
                   help="finite-amplitude chart: epsilon in [0, max], max < 1")
    return p


def _amplitudes(text: str) -> list[float]:
    if text.strip().lower() == "none":
        return []
    values = []
    for item in text.split(","):
        try:
            number = float(item.strip())
        except ValueError:
            raise InputError(f"--amplitudes must be a number, got {item.strip()!r}") from None
        value = check_finite("--amplitudes", number)
        if not 0.0 < value < math.pi:
            raise InputError(f"--amplitudes must lie in (0, pi) rad, got {item.strip()!r}")
        values.append(value)
    return sorted(set(values))


def _settings(args) -> dict:
    res = check_int_range("--resolution", args.resolution, 2, 4000)
    q_max = check_positive("--q-max", args.q_max)
    a_min, a_max = (check_finite("--a-range", v) for v in args.a_range)
    w_min, w_max = (check_positive("--omega-range", v) for v in args.omega_range)
    eps_max = check_positive("--epsilon-max", args.epsilon_max)
    fa_lo, fa_hi = (check_positive("--amplitude-omega-range", v)
                    for v in args.amplitude_omega_range)
    fa_eps = check_positive("--amplitude-epsilon-max", args.amplitude_epsilon_max)
    if not a_min < a_max or not w_min < w_max or not fa_lo < fa_hi:
        raise InputError(f"ranges must be increasing, got a {args.a_range}, "
                         f"omega {args.omega_range}, amplitude omega "
                         f"{args.amplitude_omega_range}")
    for name, value in (("--epsilon-max", eps_max), ("--amplitude-epsilon-max", fa_eps)):
        if value >= 1:
            raise InputError(f"{name} must be < 1 (r > 0), got {value!r}")
    return {"resolution": res, "q_range": [0.0, q_max], "a_range": [a_min, a_max],
            "omega_ratio_range": [w_min, w_max], "epsilon_range": [0.0, eps_max],
            "tongues": check_int_range("--tongues", args.tongues, 1, 8),
            "length_m": check_positive("--length", args.length),
            "g_m_s2": check_positive("--g", args.g),
            "amplitudes_rad": _amplitudes(args.amplitudes),
            "amplitude_grid": [check_int_range("--amplitude-grid", n, 3, 2000)
                               for n in args.amplitude_grid],
            "amplitude_omega_ratio_range": [fa_lo, fa_hi],
            "amplitude_epsilon_range": [0.0, fa_eps]}


def read_forcings(path: str) -> pd.DataFrame:
    """Read and check a forcings CSV (``label, omega_ratio, epsilon`` and optional
    ``amplitude, swing_ratio, measured_swing_ratio``)."""
    try:
        table = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"--forcings {path!r}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x}"
                         f" at offset {exc.start})") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"--forcings: cannot read {path!r}: {exc}") from None
    missing = {"label", "omega_ratio", "epsilon"} - set(table.columns)
    if missing:
        raise InputError(f"--forcings {path!r} lacks column(s) {', '.join(sorted(missing))}")
    extra = [c for c in _OPTIONAL_FORCING_COLUMNS if c in table.columns]
    for row in table.itertuples(index=False):
        check_positive(f"omega_ratio of forcing {row.label!r}", row.omega_ratio)
        eps = check_nonnegative(f"epsilon of forcing {row.label!r}", row.epsilon)
        if eps >= 1:
            raise InputError(f"epsilon of forcing {row.label!r} must be < 1, got {eps!r}")
        for column in extra:  # optional: empty where a run has no swing to measure
            if not pd.isna(getattr(row, column)):
                check_positive(f"{column} of forcing {row.label!r}", getattr(row, column))
    return table[["label", "omega_ratio", "epsilon", *extra]].astype(
        {c: float for c in ("omega_ratio", "epsilon", *extra)})


def _forcing_outputs(settings, forcings, hill, boundaries, omega0, out) -> None:
    from study.figures.charts import hill_forcings_figure

    placed = charts.place_forcings(forcings)
    zoom = charts.zoom_chart(placed, settings["epsilon_range"][1], settings["resolution"])
    write_csv(out / "forcings_placed.csv", placed)
    write_csv(out / "hill_zoom_chart.csv", zoom)
    save_figure(out / "hill_chart_forcings.png",
                hill_forcings_figure(hill, boundaries, placed, omega0, zoom))


def _finite_amplitude_outputs(settings, boundaries, out) -> dict:
    from study.figures.charts import finite_amplitude_figure

    amplitudes = settings["amplitudes_rad"]
    start = time.perf_counter()
    chart = charts.finite_amplitude_chart(
        amplitudes, settings["amplitude_omega_ratio_range"],
        settings["amplitude_epsilon_range"], settings["amplitude_grid"])
    chart_s = time.perf_counter() - start
    backbone = charts.backbone_frame(amplitudes)
    smallest, offset = charts.limit_offset(chart)
    write_csv(out / "finite_amplitude_chart.csv", chart)
    write_csv(out / "finite_amplitude_backbone.csv", backbone)
    save_figure(out / "finite_amplitude_chart.png",
                finite_amplitude_figure(chart, boundaries, backbone))
    worst = float(backbone["relative_error"].abs().max(skipna=False))
    limit_ok = offset <= 1 or smallest > 0.2  # the limit is checked for small A only
    return {"finite_amplitude_chart_seconds": chart_s,
            "finite_amplitude_seconds": time.perf_counter() - start,
            "backbone_max_relative_error": worst,
            "backbone_check_passed": charts.backbone_passed(backbone),
            "small_amplitude": smallest, "small_amplitude_edge_offset_cells": offset,
            "small_amplitude_check_passed": bool(limit_ok)}


def check(args) -> tuple[dict, pd.DataFrame | None]:
    """Every check before any work: the options, the forcings, memory, the output folder.

    Returns the chart settings (widened to hold the forcings) and the forcings (or None)."""
    settings = _settings(args)
    forcings = read_forcings(args.forcings) if args.forcings else None
    if forcings is not None:
        settings["omega_ratio_range"], settings["epsilon_range"] = charts.covering_ranges(
            settings["omega_ratio_range"], settings["epsilon_range"],
            charts.place_forcings(forcings))
    res = settings["resolution"]
    check_memory("--resolution", res, BYTES_PER_POINT * float(res) ** 2, "the charts")
    if settings["amplitudes_rad"]:
        n_omega, n_eps = settings["amplitude_grid"]
        check_memory("--amplitude-grid", settings["amplitude_grid"],
                     BYTES_PER_AMPLITUDE_POINT * float(n_omega) * n_eps,
                     "the finite-amplitude chart")
    check_out_dir(args.out, "mathieu", signature=SIGNATURE)
    return settings, forcings


def _charts(settings: dict, forcings, out) -> tuple[dict, list[bool]]:
    """Compute and write every chart into ``out``; the config entries and the checks."""
    from study.figures.charts import hill_chart_figure, mathieu_chart_figure

    omega0, _ = natural_frequency(constant_length_model(settings["length_m"],
                                                        g=settings["g_m_s2"]))
    start = time.perf_counter()
    mathieu = charts.mathieu_chart(settings["q_range"], settings["a_range"],
                                   settings["resolution"])
    hill = charts.hill_chart(settings["omega_ratio_range"], settings["epsilon_range"],
                             settings["resolution"])
    chart_s = time.perf_counter() - start
    boundaries = charts.boundary_frame(settings["q_range"], settings["omega_ratio_range"],
                                       settings["epsilon_range"][1], settings["tongues"])
    error = charts.boundary_error(boundaries)
    write_csv(out / "mathieu_chart.csv", mathieu)
    write_csv(out / "hill_chart.csv", hill)
    write_csv(out / "tongue_boundaries.csv", boundaries)
    save_figure(out / "mathieu_chart.png", mathieu_chart_figure(mathieu, boundaries))
    save_figure(out / "hill_chart.png", hill_chart_figure(hill, boundaries, omega0))
    if forcings is not None:
        write_csv(out / "forcings.csv", forcings)
        _forcing_outputs(settings, forcings, hill, boundaries, omega0, out)
    finite = (_finite_amplitude_outputs(settings, boundaries, out)
              if settings["amplitudes_rad"] else {})
    checks = [error <= charts.MAX_BOUNDARY_ERROR] + [
        finite[k] for k in ("backbone_check_passed", "small_amplitude_check_passed")
        if k in finite]
    return {"omega0_rad_s": omega0, "omega0_source": "control.damp of the constant-length "
            "model (models.linear)", "chart_seconds": chart_s,
            "max_boundary_error_vs_scipy": error,
            "boundary_check_passed": error <= charts.MAX_BOUNDARY_ERROR, **finite}, checks


def run(args) -> int:
    """Compute, write and check the charts; 0 if every check passed, else 1."""
    settings, forcings = check(args)
    announce_compile(("models.floquet", "models.finite_amplitude"))
    with ResultFolder(args.out, "mathieu", signature=SIGNATURE) as folder:
        found, checks = _charts(settings, forcings, folder.path)
        config, timing = split_timings({
            **settings, "forcings": "forcings.csv" if forcings is not None else None,
            **found})
        write_json(folder.path / "mathieu_config.json", config)
        write_json(folder.path / "mathieu_timing.json", timing)
    finite = "" if "finite_amplitude_seconds" not in found else (
        f", finite amplitude {found['finite_amplitude_seconds']:.1f} s, backbone error "
        f"{found['backbone_max_relative_error']:.1e}")
    _LOG.info("mathieu: charts %.2f s, boundary error vs scipy %.2e%s -> %s",
              found["chart_seconds"], found["max_boundary_error_vs_scipy"], finite, args.out)
    return 0 if all(checks) else 1
