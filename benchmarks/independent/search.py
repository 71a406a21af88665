"""The search: structured closed-loop starts, a coarse-mesh ranking, the best carried to a
fine mesh, basin hopping around the best, and the switching-time polish of the best few,
each checked by DOP853.

Starts (seeded). A start is a cable-length profile r_ref(t) (shorten to a random length by
a random time, drift, return to a random allowed final length) tracked by a phase-locked
law: with v the rate that reaches r_ref half a swing ahead, pull in while the quarter phase
is below s = (let - v) / (pull + let), let out above it (the pull fraction s of each quarter
gives the net rate v for a harmonic swing), s jittered by a random slow function of time
(random switch phases). Under a stroke budget the law pulls in below p and lets out above
1 - q, coasting between, with p and q spending the budget at a random rate over a random
window of the horizon. The first start tracks a steady descent.

A taut cable bounds the swing: at an amplitude A the tension at the turning point is
g cos A, so the energy must stay below g r (1 - cos A_max) with A_max <= pi/2. Each start
draws a ceiling A_max just below pi/2; once the swing's energy reaches g r (1 - cos A_max)
the law stops pulling in and lets out only where letting out adds energy
(dE/dt = u (g (1 - cos theta) - r omega^2) > 0, near the turning points), so the swing
rides the ceiling while the cable lengthens instead of going over the top. Without the
ceiling the starts of a large release angle or a short cable went over the top and left
the cable slack (measured on p10 and p18: tension down to -9 m/s^2 on every start).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .check import Check, check_arcs
from .nlp import MeshNLP, MeshSolution, arcs_from_mesh, cut_at_turns, merge_arcs, polish
from .problem import Case, energy, final_length_bounds, phase, rk4, swing_period

__all__ = ["Settings", "Outcome", "search", "rollout", "random_start"]


@dataclass(frozen=True)
class Settings:
    """How wide the search runs.

    starts : random structured starts solved on the coarse mesh.  ceiling_starts : more of
    them whose law rides an energy ceiling (their own seeded generator, so the first
    ``starts`` are the same with or without them).  hops : basin-hopping perturbations of
    the best coarse optimum.  carried : how many of the best distinct coarse optima are
    solved again on the fine mesh, besides the best of each kind of start.  The best
    coarse optimum is polished too.  polished : how many of the best distinct fine optima
    get the switching-time polish.  coarse_per_swing, fine_per_swing : intervals per
    small-angle swing at the initial length.  max_intervals : cap on either mesh.
    rounds : polish rounds (the structure found again between them).  steps_per_swing :
    the polish's RK4 steps per small-angle swing at an arc's shortest cable.
    """

    starts: int = 30
    ceiling_starts: int = 15
    carried: int = 3
    hops: int = 10
    polished: int = 3
    coarse_per_swing: int = 20
    fine_per_swing: int = 40
    max_intervals: int = 800
    rounds: int = 2
    steps_per_swing: int = 80


@dataclass(frozen=True)
class Outcome:
    """The search's answer on one case.

    gain : best DOP853-verified E(T)/E(0) (nan when nothing verified).  check : its Check.
    u, durations : its arcs.  mesh_gains : every coarse optimum's gain (the landscape).
    hops_accepted : basin hops that improved.  starts : starts solved.  time_s, cpu_s : wall
    and CPU time of this process (s).
    """

    case: Case
    gain: float
    check: Check | None
    u: np.ndarray
    durations: np.ndarray
    mesh_gains: tuple
    fine_gains: tuple
    hops_accepted: int
    starts: int
    time_s: float
    cpu_s: float
    log: tuple = field(default=())


def _clip_u(case: Case, x: np.ndarray, u: float, used: float, dt: float) -> float:
    if (x[2] <= case.min_length and u < 0) or (x[2] >= case.max_length and u > 0):
        return 0.0
    if case.has_budget and used + abs(u) * dt > case.stroke:
        return 0.0
    return u


def rollout(case: Case, n: int, law, substeps: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Roll a closed-loop law ``law(t, x, used) -> u`` out by RK4 at substeps per interval;
    return u averaged on each of the n intervals (m/s) and the states at the nodes."""
    h = case.duration / n
    dt = h / substeps
    x, t, used = case.x0, 0.0, 0.0
    U, X = np.zeros(n), [x]
    for k in range(n):
        acc = 0.0
        for _ in range(substeps):
            u = _clip_u(case, x, float(law(t, x, used)), used, dt)
            x = rk4(x, u, dt, case.g)
            used += abs(u) * dt
            acc += u
            t += dt
        U[k] = acc / substeps
        X.append(x)
    return U, np.array(X)


def replay(case: Case, u: np.ndarray, substeps: int = 4) -> np.ndarray:
    """Open-loop RK4 states at the nodes of a piecewise-constant u."""
    h = case.duration / len(u)
    x, X = case.x0, [case.x0]
    for uk in u:
        for _ in range(substeps):
            x = rk4(x, float(uk), h / substeps, case.g)
        X.append(x)
    return np.array(X)


def _jitter(rng, T: float, amplitude: float):
    k = rng.integers(1, 6, size=3)
    a = rng.normal(0, amplitude, size=3) / np.sqrt(3)
    phi = rng.uniform(0, 2 * np.pi, size=3)
    bias = rng.normal(0, amplitude / 2)
    return lambda t: bias + float(np.sum(a * np.sin(2 * np.pi * k * t / T + phi)))


def _profile(case: Case, rng, steady: bool, reach: float = 0.3):
    """Random knots (t, r_ref) of a length profile from r(0) to an allowed r(T), r(T) at
    most ``reach`` of the let-out over the horizon above its lower bound."""
    T, r0 = case.duration, case.length
    low, high = final_length_bounds(case)
    span = min(high, case.max_length, low + reach * case.let * T)
    r_end = low if (steady or rng.random() < 0.5) else rng.uniform(low, max(low, span))
    if steady:
        return np.array([0.0, T]), np.array([r0, r_end])
    floor = max(case.min_length, 0.05 * r0)
    r_low = r0 if rng.random() < 0.2 else math.exp(rng.uniform(math.log(floor),
                                                                math.log(r0)))
    t1 = rng.uniform(0.05, 0.6) * T
    t2 = rng.uniform(t1, 0.95 * T)
    r_mid = min(case.max_length, r_low * rng.uniform(1.0, 3.0))
    return np.array([0.0, t1, t2, T]), np.array([r0, r_low, r_mid, r_end])


def _ride_ceiling(case: Case, x: np.ndarray, let_anywhere: bool) -> float:
    """At the energy ceiling: let out where it adds energy (near a turning point), else
    coast; or let out anywhere (the swing then falls below the ceiling and the law pumps
    it back, lengthening the cable faster) (m/s)."""
    theta, omega, r = x
    adds = case.g * (1 - math.cos(theta)) > r * omega**2
    return case.let if (let_anywhere or adds) else 0.0


def _tracking_law(case: Case, knots_t, knots_r, jitter, budget_window,
                  ceiling: float | None = None, let_anywhere: bool = False):
    """The phase-locked law tracking r_ref (see the module docstring); ``ceiling`` is
    A_max (rad), the amplitude above which it stops pumping (None: no ceiling);
    ``let_anywhere`` is the way it rides the ceiling (:func:`_ride_ceiling`)."""
    T, pull, let = case.duration, case.pull, case.let
    top = math.inf if ceiling is None else 1 - math.cos(min(ceiling, math.pi / 2))

    def law(t, x, used):
        if energy(x, case.g) >= case.g * x[2] * top:
            return _ride_ceiling(case, x, let_anywhere)
        ahead = max(0.5 * swing_period(x[2], case.g), 1e-3)
        t_ahead = min(t + ahead, T)
        tau = max(t_ahead - t, 1e-3)
        v = (float(np.interp(t_ahead, knots_t, knots_r)) - x[2]) / tau
        p_now = phase(x, case.g)
        if not case.has_budget:
            s = float(np.clip((let - v) / (pull + let) + jitter(t), 0.0, 1.0))
            return -pull if p_now < s else let
        ta, tb, factor = budget_window
        inside = ta <= t <= tb
        rate = factor * (case.stroke - used) / max(tb - t, 1e-3) if inside else abs(v)
        c = max(rate, abs(v))
        p = float(np.clip((c - v) / (2 * pull) + jitter(t), 0.0, 1.0))
        q = float(np.clip((c + v) / (2 * let) + jitter(t + 0.37 * T), 0.0, 1.0))
        if p + q > 1:
            p, q = p / (p + q), q / (p + q)
        return -pull if p_now < p else (let if p_now > 1 - q else 0.0)

    return law


def random_start(case: Case, n: int, rng, steady: bool = False, ceiling: bool = False):
    """One structured start on n intervals: (u, x) at the nodes (see the module docstring);
    ``ceiling``: the law rides an energy ceiling and its length profile reaches further."""
    knots_t, knots_r = _profile(case, rng, steady, 0.6 if ceiling else 0.3)
    jitter = (lambda t: 0.0) if steady else _jitter(rng, case.duration, 0.15)
    ta = rng.uniform(0, 0.7) * case.duration
    window = (ta, rng.uniform(ta + 0.2 * case.duration, case.duration), rng.uniform(0.6, 1.2))
    if not ceiling:
        return rollout(case, n, _tracking_law(case, knots_t, knots_r, jitter, window))
    amplitude = 1.5 if steady else rng.uniform(1.3, 1.56)
    let_anywhere = (not steady) and rng.random() < 0.5
    return rollout(case, n, _tracking_law(case, knots_t, knots_r, jitter, window, amplitude,
                                          let_anywhere))


def _intervals(case: Case, per_swing: int, cap: int) -> int:
    swings = case.duration / swing_period(case.length, case.g)
    return int(min(cap, max(60, math.ceil(per_swing * swings))))


def _resample(u: np.ndarray, n: int) -> np.ndarray:
    idx = np.minimum((np.arange(n) + 0.5) * len(u) / n, len(u) - 1e-9).astype(int)
    return u[idx]


def _hop(case: Case, best: MeshSolution, rng) -> np.ndarray:
    """A perturbation of the best optimum's u: a time shift of a window, smooth
    noise, or a new length profile near its r(t) tracked by the phase-locked law."""
    u, n = best.u.copy(), len(best.u)
    kind = rng.integers(3)
    a = int(rng.integers(0, n - 2))
    b = int(min(n, a + rng.integers(n // 10 + 2, n // 2 + 3)))
    if kind == 0:
        u[a:b] = np.roll(u[a:b], int(rng.choice([-3, -2, -1, 1, 2, 3])))
        return u
    if kind == 1:
        noise = np.convolve(rng.normal(0, 1, n), np.ones(5) / 5, mode="same")
        return np.clip(u + 0.3 * (case.pull + case.let) * noise, -case.pull, case.let)
    t = np.linspace(0, case.duration, n + 1)
    r = best.x[:, 2] * np.exp(rng.normal(0, 0.15) * np.sin(np.pi * t / case.duration))
    r[-1] = best.x[-1, 2]
    # a best that swings near the horizontal is hopped along its own ceiling
    swing = float(np.abs(best.x[:, 0]).max())
    law = _tracking_law(case, t, np.clip(r, case.min_length, case.max_length),
                        _jitter(rng, case.duration, 0.05),
                        (0.0, case.duration, 1.0), swing if swing >= 1.3 else None)
    return rollout(case, n, law)[0]


def _polish_best(case: Case, sol: MeshSolution, h: float, settings: Settings, log: list):
    """Switching-time polish of one mesh optimum, round by round; the best verified."""
    arcs, free = arcs_from_mesh(case, sol.u, h)
    best = None
    for rnd in range(settings.rounds):
        arcs, free = cut_at_turns(case, arcs, free)
        pol = polish(case, arcs, free, settings.steps_per_swing)
        chk = check_arcs(case, pol.u, pol.durations)
        log.append(f"polish round {rnd}: {len(arcs)} arcs, {pol.status}, NLP {pol.gain:.6f}, "
                   f"DOP853 {chk.gain:.6f} feasible={chk.feasible} {chk.reason}")
        if chk.feasible and (best is None or chk.gain > best[0].gain):
            best = (chk, pol.u, pol.durations)
        if not pol.success:
            break
        arcs, free = merge_arcs(case, pol.u, pol.durations, arcs)
    return best


def _usable(s: MeshSolution) -> bool:
    """Converged, or stopped at IPOPT's iteration limit: the latter's control is still a
    candidate (only the DOP853 check of what is finally reported decides)."""
    return (s.success or s.status == "Maximum_Iterations_Exceeded") and np.isfinite(s.gain)


def _honest(case: Case, s: MeshSolution) -> MeshSolution:
    """A mesh solution ranked by what its control does: a converged one as it is; one
    stopped at the iteration limit replayed open loop (its NLP gain is that of an
    infeasible iterate: measured on p10, 34.2 on the coarse mesh whose fine re-solve gave
    6.7), kept with the replayed gain when the replay keeps the cable taut and the length
    bounds at the nodes, else marked infeasible."""
    if s.success or not _usable(s):
        return s
    x = replay(case, s.u)
    tension = case.g * np.cos(x[:, 0]) + x[:, 2] * x[:, 1] ** 2
    low, high = final_length_bounds(case)
    taut = tension.min() >= case.min_tension - 1e-3 and low - 1e-6 <= x[-1, 2] <= high + 1e-6
    inside = x[:, 2].min() >= case.min_length - 1e-6 and x[:, 2].max() <= case.max_length + 1e-6
    gain = float(energy(x[-1], case.g) / energy(case.x0, case.g))
    status = s.status if taut and inside else "Maximum_Iterations_Exceeded_infeasible"
    return MeshSolution(False, status, s.iterations, s.u, x, gain)


def _distinct(solutions: list[MeshSolution], count: int) -> list[MeshSolution]:
    """The best ``count`` usable optima whose gains differ by more than 1e-4 relative."""
    out = []
    for s in sorted((s for s in solutions if _usable(s)), key=lambda s: -s.gain):
        if all(abs(s.gain - o.gain) > 1e-4 * abs(o.gain) for o in out):
            out.append(s)
        if len(out) == count:
            break
    return out


def _coarse_starts(case: Case, coarse: MeshNLP, count: int, rng, ceiling: bool,
                   log: list) -> list[MeshSolution]:
    """``count`` structured starts (the first steady) solved on the coarse mesh, each
    logged with its gain, IPOPT status and r(T)."""
    out = []
    for i in range(count):
        u, x = random_start(case, coarse.n, rng, steady=(i == 0), ceiling=ceiling)
        out.append(_honest(case, coarse.solve(u, x)))
        log.append(f"{'ceiling ' if ceiling else ''}start {i}: coarse {out[-1].gain:.4f} "
                   f"{out[-1].status} {out[-1].iterations} it, r(T) {out[-1].x[-1, 2]:.2f} m")
    return out


def search(case: Case, settings: Settings = Settings()) -> Outcome:
    """Run the independent search on one case (seeded by ``case.seed``)."""
    t0, c0 = time.perf_counter(), time.process_time()
    rng = np.random.default_rng(case.seed)
    log: list[str] = []
    nc = _intervals(case, settings.coarse_per_swing, settings.max_intervals)
    nf = _intervals(case, settings.fine_per_swing, settings.max_intervals)
    coarse = MeshNLP(case, nc)
    mesh = _coarse_starts(case, coarse, settings.starts, rng, False, log)
    ceiling_rng = np.random.default_rng([case.seed, 1])
    riding = _coarse_starts(case, coarse, settings.ceiling_starts, ceiling_rng, True, log)
    families = [_distinct(mesh, 1), _distinct(riding, 1)]
    mesh += riding
    ok = [s for s in mesh if _usable(s)]
    log.append(f"coarse N={nc}: {len(mesh)} starts, best "
               f"{max((s.gain for s in ok), default=math.nan):.4f}")
    accepted = 0
    if ok:
        best = max(ok, key=lambda s: s.gain)
        for _ in range(settings.hops):
            u = _hop(case, best, rng)
            trial = _honest(case, coarse.solve(u, replay(case, u)))
            mesh.append(trial)
            if _usable(trial) and trial.gain > best.gain * (1 + 1e-7):
                best, accepted = trial, accepted + 1
    log.append(f"coarse hops: {settings.hops}, accepted {accepted}")
    fine = MeshNLP(case, nf)
    fines = []
    carried = _distinct(mesh, settings.carried)
    carried += [s for f in families for s in f if all(s is not c for c in carried)]
    for s in carried:
        u = _resample(s.u, nf)
        fines.append(_honest(case, fine.solve(u, replay(case, u))))
        log.append(f"fine from coarse {s.gain:.4f}: {fines[-1].gain:.4f} {fines[-1].status}")
    best_fine = max((s.gain for s in fines if _usable(s)), default=math.nan)
    log.append(f"fine N={nf}: best {best_fine:.4f}")
    verified = []
    # the best fine optima and the best coarse one (a fine re-solve may fall from it)
    candidates = [(s, nf) for s in _distinct(fines, settings.polished)]
    candidates += [(s, nc) for s in _distinct(mesh, 1)]
    for s, n in candidates:
        res = _polish_best(case, s, case.duration / n, settings, log)
        if res is not None:
            verified.append(res)
        mesh_check = check_arcs(case, s.u, np.full(n, case.duration / n))
        if mesh_check.feasible:
            verified.append((mesh_check, s.u, np.full(n, case.duration / n)))
    if verified:
        chk, u, d = max(verified, key=lambda v: v[0].gain)
    else:
        chk, u, d = None, np.zeros(0), np.zeros(0)
    return Outcome(case, chk.gain if chk else math.nan, chk, u, d,
                   tuple(s.gain for s in mesh), tuple(s.gain for s in fines), accepted,
                   settings.starts + settings.ceiling_starts, time.perf_counter() - t0,
                   time.process_time() - c0, tuple(log))
