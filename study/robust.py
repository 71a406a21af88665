"""The robustness study: a law designed on the model, played on rigs that are not the model.

Rigs are drawn around the problem's nominal rig (issue 22): θ(0) ±10 %, r(0) ±5 cm,
g ±0.5 %, pivot damping 0-0.01 1/s and air drag 0-0.01 1/m, an angle sensor with 1 mrad of
noise sampled every 5 ms, an actuation delay of 0-20 ms and a winch acceleration bound
from 5 m/s² to infinity (``1 / a_max`` uniform on [0, 1/5]). Rig 0 is the nominal rig
(the model's θ(0), r(0) and g, no losses, no delay, an ideal winch; the same sensor).

Four laws:

- ``open_loop``: the nominal optimum's arcs, commanded at their times;
- ``feedback``: :func:`ocp.loss_schedule.policy_from_designs` of the nominal optimum and
  the nominal rig's optima with the losses of :data:`DESIGN_LOSSES` (the law's design: it
  chooses between them by the amplitude decay it senses while the cable is shortened);
- ``heuristic``: the paper's phase rule (impulses at phases 0.05 and 0.95, 0.1 s);
- ``reoptimised``: on a subset (rigs 1 to ``subset``, drawn like all the others, losses
  included), each rig's own optimum (``ocp.solve`` with the rig's θ(0), r(0), g, damping
  and drag), commanded at its times through the rig's own winch; :func:`rig_problem` is
  the one place where a rig becomes a problem.

Each rig's own optimum is the reference: every law's gain on a subset rig is divided by
it. Every solve (the nominal optimum, the designs, the re-optimised rigs) can be cached
(:func:`cached_solve`), keyed on the rig's full problem, the method and the code. Every
realised command is replayed by DOP853 (:func:`models.closed_loop.replay_arcs`)
and its gain compared with the closed loop's.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from models.checks import InputError
from models.closed_loop import ImpulseLaw, Rig, ScheduleLaw, replay_arcs, simulate_closed_loop
from ocp.policy import AMPLITUDE_GAIN, TAUT_MARGIN
from ocp.problem import Problem

log = logging.getLogger(__name__)

__all__ = ["RigFamily", "RobustStudy", "Optimum", "cached_solve", "run_study", "draw_rigs",
           "rig_problem", "schedule_of",
           "design_problems", "DESIGN_LOSSES",
           "laws_of", "laws_of_arcs", "play", "replay_frame", "summary_of", "LAWS",
           "REPLAY_TOLERANCE"]

DESIGN_LOSSES = ((0.0025, 0.0025), (0.005, 0.005), (0.0075, 0.0075))
"""Damping (1/s) and drag (1/m) of the nominal rig's optima the feedback law is designed on,
besides the lossless one (see :func:`design_problems`)."""

LAWS = ("open_loop", "feedback", "heuristic", "reoptimised")
"""The laws compared, in the order of robust.csv."""

REPLAY_TOLERANCE = 1e-6
"""A gain is verified when DOP853 on its realised arcs agrees to this (relative), and the
arcs hold the speed and acceleration bounds."""

ROBUST_COLUMNS = ("rig", "law", "theta0", "length", "g", "damping", "drag", "noise", "delay",
                  "max_acceleration", "gain", "verified")


@dataclass(frozen=True)
class RigFamily:
    """How the rigs are drawn around the nominal one (fractions and absolute spreads).

    Attributes
    ----------
    theta_fraction, length_spread, g_fraction : float
        θ(0) × U(1 ± theta_fraction), r(0) + U(± length_spread) m, g × U(1 ± g_fraction).
    max_damping, max_drag : float
        b ~ U(0, max_damping) 1/s, k ~ U(0, max_drag) 1/m.
    noise, sample_period, max_delay : float
        Sensor deviation (rad), sampling period (s), delay ~ U(0, max_delay) s.
    min_acceleration : float
        ``1 / a_max ~ U(0, 1 / min_acceleration)``, m/s².
    """

    theta_fraction: float = 0.10
    length_spread: float = 0.05
    g_fraction: float = 0.005
    max_damping: float = 0.01
    max_drag: float = 0.01
    noise: float = 1e-3
    sample_period: float = 0.005
    max_delay: float = 0.02
    min_acceleration: float = 5.0


def draw_rigs(problem: Problem, count: int, seed: int, subset: int,
              family: RigFamily | None = None) -> list[Rig]:
    """Rig 0 nominal, every other rig drawn from the family (damping and drag included);
    rigs 1..subset are the ones re-optimised."""
    family = family or RigFamily()
    if not 0 <= subset < count:
        raise InputError(f"--subset must lie in [0, --rigs) = [0, {count}), got {subset!r}")
    pend, lim = problem.pendulum, problem.limits
    base = Rig(theta0=pend.theta, length=pend.length, g=pend.g, noise=family.noise,
               sample_period=family.sample_period, pull_speed=lim.pull_speed,
               let_speed=lim.let_speed, min_length=lim.min_length, max_length=lim.max_length)
    rng = np.random.default_rng(seed)
    rigs = [base]
    for _ in range(1, count):
        u = rng.uniform(size=7)
        inverse_acceleration = u[6] / family.min_acceleration
        rigs.append(dataclasses.replace(
            base, theta0=pend.theta * (1 + family.theta_fraction * (2 * u[0] - 1)),
            length=pend.length + family.length_spread * (2 * u[1] - 1),
            g=pend.g * (1 + family.g_fraction * (2 * u[2] - 1)),
            damping=family.max_damping * u[3], drag=family.max_drag * u[4],
            delay=family.max_delay * u[5],
            max_acceleration=1 / inverse_acceleration if inverse_acceleration > 0 else math.inf))
    return rigs


def rig_problem(problem: Problem, rig: Rig) -> Problem:
    """The optimal-forcing problem of a rig: its release angle, length and gravity.

    Raises
    ------
    InputError
        If the rig has damping or drag and :class:`ocp.problem.Pendulum` has no such
        fields (the hook for an engine that models losses).
    """
    names = {f.name for f in dataclasses.fields(problem.pendulum)}
    losses = {"damping": rig.damping, "drag": rig.drag}
    extra = {name: value for name, value in losses.items() if name in names}
    missing = [name for name, value in losses.items() if value > 0 and name not in names]
    if missing:
        raise InputError(f"rig: {', '.join(missing)} > 0, which the problem cannot carry "
                         f"(ocp.problem.Pendulum has no {', '.join(missing)} field)")
    pendulum = dataclasses.replace(problem.pendulum, theta=rig.theta0, length=rig.length,
                                   g=rig.g, **extra)
    return dataclasses.replace(problem, pendulum=pendulum)


def design_problems(problem: Problem, losses=DESIGN_LOSSES) -> list[Problem]:
    """The nominal problem and, for each ``(damping, drag)`` of ``losses``, the nominal rig
    with those losses: the optima the feedback law is read from. Only the nominal rig's
    design enters the law, never a drawn rig's."""
    from ocp.loss_schedule import lossy

    return [problem, *(lossy(problem, b, k) for b, k in losses)]


@dataclass(frozen=True)
class Arc:
    """One arc of an optimum: ``start``, ``duration`` (s), cable speed ``u`` (m/s)."""

    start: float
    duration: float
    u: float


@dataclass(frozen=True)
class Optimum:
    """What the study keeps of a solve: the problem, the solver's status, the re-simulated
    gain and the exact-switch arcs (:class:`Arc`)."""

    problem: Problem
    success: bool
    status: str
    message: str
    resimulated_gain: float
    arcs: tuple

    def record(self) -> dict:
        """The JSON form stored in the cache (the problem is its key)."""
        return {"success": self.success, "status": self.status, "message": self.message,
                "resimulated_gain": self.resimulated_gain,
                "arcs": [[a.start, a.duration, a.u] for a in self.arcs]}


def _stored_optimum(record: dict) -> str | None:
    """Why a cached record is not an :class:`Optimum` (None if it is)."""
    missing = [k for k in ("success", "status", "message", "resimulated_gain", "arcs")
               if k not in record]
    return f"it lacks {', '.join(missing)}" if missing else None


def cached_solve(problem: Problem, method, folder=None, version: str = "") -> Optimum:
    """``ocp.solve(problem, method)`` as an :class:`Optimum`, looked up first in
    ``folder`` (:mod:`study.cache`, keyed on the full configuration and ``version``, the
    code version) and stored there when it succeeded; no cache when ``folder`` is None."""
    from ocp import solve
    from ocp.problem import config_to_dict
    from study.cache import case_key, load_case, store_case

    config = config_to_dict(problem, method) if folder is not None else {}
    key = case_key(config, version) if folder is not None else ""
    stored = (load_case(folder, key, config, version, _stored_optimum)
              if folder is not None else None)
    if stored is not None:
        arcs = tuple(Arc(*map(float, arc)) for arc in stored["arcs"])
        return Optimum(problem, bool(stored["success"]), str(stored["status"]),
                       str(stored["message"]), float(stored["resimulated_gain"]), arcs)
    result = solve(problem, method)
    optimum = Optimum(problem, bool(result.success), str(result.status), str(result.message),
                      float(result.resimulated_gain),
                      tuple(Arc(float(a.start), float(a.duration), float(a.u))
                            for a in result.arcs))
    if folder is not None and optimum.success:
        store_case(folder, key, config, version, optimum.record())
    return optimum


def schedule_of(result) -> ScheduleLaw:
    """An optimum's arcs as an open-loop command."""
    arcs = [a for a in result.arcs if a.duration > 0]
    return ScheduleLaw(np.array([a.start for a in arcs]), np.array([a.u for a in arcs]))


def laws_of(problem: Problem, optimum, policy, length_margin: float) -> dict:
    """The nominal laws: open loop, feedback and the heuristic."""
    arcs = [(a.start, a.duration, a.u) for a in optimum.arcs]
    return laws_of_arcs(problem, arcs, policy, length_margin)


def laws_of_arcs(problem: Problem, arcs, policy, length_margin: float) -> dict:
    """As :func:`laws_of`, from the optimum's arcs ``(start, duration, u)``."""
    pend = problem.pendulum
    kept = [a for a in arcs if a[1] > 0]
    schedule = ScheduleLaw(np.array([a[0] for a in kept]), np.array([a[2] for a in kept]))
    return {"open_loop": schedule, "feedback": policy.law,
            "heuristic": ImpulseLaw(nominal_length=pend.length, nominal_g=pend.g,
                                    length_margin=length_margin)}


def play(rigs: list[Rig], law, horizon: float, seed: int) -> tuple[list, float]:
    """Every rig under one law (noise seeds ``seed + rig index``); the runs and the wall
    time, s."""
    started = time.perf_counter()
    runs = simulate_closed_loop(rigs, law, horizon, seeds=seed + np.arange(len(rigs)))
    return runs, time.perf_counter() - started


def replay_frame(run, rig: Rig, tolerance: float = REPLAY_TOLERANCE) -> dict:
    """DOP853 on a run's realised arcs: its gain, the agreement, and the bounds.

    ``verified``: the gains agree to ``tolerance`` and the arcs hold the speed and
    acceleration bounds (no arc dropped). ``length_held`` is reported beside it: an
    open-loop schedule commanded through a delayed winch with a finite acceleration has no
    guard and can run past a length bound its ideal optimum touched.
    """
    replay = replay_arcs(run.arcs, rig)
    error = abs(replay["gain"] - run.gain) / abs(run.gain) if replay["success"] else math.inf
    slack = 1e-9  # m/s and m: the rounding of a ramp's end speed, u + a * duration
    ok = bool(replay["success"])
    bounds = bool(ok and replay["max_speed"] <= rig.let_speed + slack
                  and replay["min_speed"] >= -rig.pull_speed - slack
                  and replay["max_abs_acceleration"] <= rig.max_acceleration * (1 + 1e-12)
                  and run.stats["overflow"] == 0)
    length = bool(ok and replay["min_length"] >= rig.min_length - slack
                  and replay["max_length"] <= rig.max_length + slack)
    return {"replay_gain": replay["gain"], "replay_error": error, "bounds_held": bounds,
            "length_held": length, "verified": bool(error <= tolerance and bounds)}


def summary_of(frame: pd.DataFrame) -> dict:
    """Per law, on the re-optimised subset: median and 10th percentile of gain over the
    rig's own optimum (and the count); on rig 0, the gain and its ratio to the optimum."""
    out = {}
    reference = frame[frame.law == "reoptimised"].set_index("rig")["reference_gain"]
    for law in LAWS:
        rows = frame[(frame.law == law) & frame.rig.isin(reference.index)]
        ratio = rows["gain"].to_numpy() / reference.loc[rows["rig"]].to_numpy()
        nominal = frame[(frame.law == law) & (frame.rig == 0)]
        out[law] = {
            "subset_rigs": int(ratio.size),
            "median_ratio": float(np.median(ratio)) if ratio.size else math.nan,
            "p10_ratio": float(np.percentile(ratio, 10)) if ratio.size else math.nan,
            "min_ratio": float(ratio.min()) if ratio.size else math.nan,
            "all_rigs": int((frame.law == law).sum()),
            "median_gain": float(frame[frame.law == law]["gain"].median()),
            "nominal_gain": float(nominal["gain"].iloc[0]) if len(nominal) else math.nan,
            "verified": int(frame[frame.law == law]["verified"].sum()),
            "slack_rigs": int((frame[frame.law == law]["min_tension"] < 0).sum()),
            "length_bound_missed": int((~frame[frame.law == law]["length_held"]).sum()),
        }
    return out


@dataclass(frozen=True)
class RobustStudy:
    """What :func:`run_study` measured.

    Attributes
    ----------
    frame : pandas.DataFrame
        One row per rig and law (robust.csv).
    arcs : pandas.DataFrame
        Every realised command: ``rig, law, start, duration, u, a`` (robust_arcs.csv).
    policy : ocp.policy.FeedbackPolicy
    summary : dict
        ``laws`` (see :func:`summary_of`), the nominal optimum, the solves' statuses.
    timings : dict of str to float
        Wall times, s (``closed_loop_<law>_time_s`` for all rigs at once).
    success : bool
        Every solve succeeded and every gain was verified.
    """

    frame: pd.DataFrame
    arcs: pd.DataFrame
    policy: object
    summary: dict
    timings: dict
    success: bool


def _rows(rigs, law: str, runs, reference: dict) -> list[dict]:
    rows = []
    for index, (rig, run) in enumerate(zip(rigs, runs, strict=True)):
        if run is None:
            continue
        ref = reference.get(index, (math.nan, ""))
        rows.append({"rig": index, "law": law, **{name: getattr(rig, name) for name in (
            "theta0", "length", "g", "damping", "drag", "noise", "delay",
            "max_acceleration")}, "gain": run.gain, "reference_gain": ref[0],
            "ratio": run.gain / ref[0], "min_tension": run.stats["min_tension"],
            "min_tension_exact": run.stats["min_tension_exact"],
            "min_length": run.stats["min_length"], "max_length": run.stats["max_length"],
            "max_abs_acceleration": run.stats["max_abs_acceleration"], "solve_status": ref[1]})
    return rows


def _reoptimise(problem: Problem, method, rigs, subset: int, optimum, seed: int, progress,
                cache):
    """Rig 0's optimum is the nominal one; rigs 1..subset are solved on their own
    (``cache``: the arguments of :func:`cached_solve` after the method)."""
    from tqdm.auto import tqdm

    runs, reference, statuses = [None] * len(rigs), {}, {}
    started = time.perf_counter()
    for index in tqdm(range(subset + 1), desc="re-optimised rigs", disable=not progress):
        rig = rigs[index]
        result = optimum if index == 0 else cached_solve(rig_problem(problem, rig), method,
                                                         *cache)
        statuses[index] = {"status": result.status, "success": bool(result.success),
                           "gain": result.resimulated_gain}
        reference[index] = (result.resimulated_gain if result.success else math.nan,
                            result.status)
        if result.success:
            runs[index] = play([rig], schedule_of(result), problem.horizon.duration,
                               seed + index)[0][0]
    return runs, reference, statuses, time.perf_counter() - started


def run_study(problem: Problem, method, count: int, seed: int, subset: int, *,
              progress: bool = False, cache=None) -> RobustStudy:
    """Solve the nominal optimum, build the feedback law, and play every law on the rigs.

    ``cache``: a folder where every solve is looked up first and stored
    (:func:`cached_solve`), or None."""
    from tqdm.auto import tqdm

    from ocp.loss_schedule import policy_from_designs
    from study.cache import code_version

    solving = (cache, code_version() if cache is not None else "")
    timings = {}
    started = time.perf_counter()
    optimum = cached_solve(problem, method, *solving)
    timings["nominal_solve_time_s"] = time.perf_counter() - started
    if not optimum.success:
        raise InputError(f"the nominal optimum failed ({optimum.status}: {optimum.message}); "
                         f"no law can be built from it")
    family = RigFamily()
    started = time.perf_counter()
    designs = [optimum, *(cached_solve(p, method, *solving)
                          for p in design_problems(problem)[1:])]
    timings["design_solve_time_s"] = time.perf_counter() - started
    for design in designs[1:]:
        if not (design.success and design.arcs):
            log.warning("robust: the design optimum with damping %g, drag %g failed (%s); "
                        "the feedback law is built without it", design.problem.pendulum.damping,
                        design.problem.pendulum.drag, design.status)
    designs = [optimum, *(d for d in designs[1:] if d.success and d.arcs)]
    policy = policy_from_designs(problem, [(d.problem, [(a.start, a.duration, a.u)
                                                        for a in d.arcs]) for d in designs],
                                 length_margin=family.length_spread)
    rigs = draw_rigs(problem, count, seed, subset, family)
    T = problem.horizon.duration
    runs = {}
    for law, command in laws_of(problem, optimum, policy, family.length_spread).items():
        runs[law], timings[f"closed_loop_{law}_time_s"] = play(rigs, command, T, seed)
    runs["reoptimised"], reference, statuses, timings["reoptimised_time_s"] = _reoptimise(
        problem, method, rigs, subset, optimum, seed, progress, solving)
    rows, arcs = [], []
    started = time.perf_counter()
    for law in LAWS:
        kept = [(i, run) for i, run in enumerate(runs[law]) if run is not None]
        for row, (index, run) in zip(_rows(rigs, law, runs[law], reference),
                                     tqdm(kept, desc=f"DOP853 {law}", disable=not progress),
                                     strict=True):
            rows.append({**row, **replay_frame(run, rigs[index])})
            arcs.append(run.arcs.assign(rig=index, law=law))
    timings["replay_time_s"] = time.perf_counter() - started
    frame = pd.DataFrame(rows)
    columns = [*ROBUST_COLUMNS, *(c for c in frame.columns if c not in ROBUST_COLUMNS)]
    frame = frame[columns]
    arcs_frame = pd.concat(arcs, ignore_index=True)[["rig", "law", "start", "duration", "u",
                                                      "a"]]
    solved = all(s["success"] for s in statuses.values())
    summary = {"laws": summary_of(frame), "nominal_optimum": optimum.resimulated_gain,
               "rigs": count, "seed": seed, "subset": subset, "horizon": T,
               "solves": {str(k): v for k, v in statuses.items()},
               "replay_tolerance": REPLAY_TOLERANCE,
               "policy": {"amplitude_gain": AMPLITUDE_GAIN, "taut_margin": TAUT_MARGIN,
                          "clock": policy.law.clock, "ceiling_gain": policy.ceiling_gain,
                          "decay_until": policy.decay_until,
                          "taut_guard": policy.law.taut_guard,
                          "guard_lead": policy.law.guard_lead,
                          "designs": [{"damping": d.problem.pendulum.damping,
                                       "drag": d.problem.pendulum.drag,
                                       "gain": d.resimulated_gain} for d in designs]}}
    return RobustStudy(frame, arcs_frame, policy, summary, timings,
                       bool(solved and frame["verified"].all()))
