"""The search's own transcriptions, in CasADi: a multiple-shooting mesh NLP and a
switching-time polish.

Mesh NLP: N equal intervals, u constant on each, the state at every node a variable, each
interval integrated by a few RK4 substeps; the taut cable and |theta| are imposed at every
substep, the length bounds at the nodes (r is monotone on an interval). Under a stroke
budget u = u+ - u-, both non-negative, and h sum(u+ + u-) <= S.

Polish: the arcs of a mesh optimum (runs of u at a bound, at 0, or free) become the unknowns
with their durations free (>= 0, adding up to T), each arc integrated by RK4 substeps scaled
by its duration. Arcs are also cut at their turning points, with omega = 0 imposed at the
cut, so that the tension and |theta|, which are extreme there between jumps of u, are
bounded exactly where they are extreme (SPEC section 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .problem import Case, energy, final_length_bounds, rk4, swing_period

__all__ = ["MeshNLP", "MeshSolution", "Arc", "Polished", "polish", "arcs_from_mesh",
           "cut_at_turns", "merge_arcs", "simulate_arcs"]

IPOPT = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
         "ipopt.tol": 1e-9, "ipopt.acceptable_tol": 1e-6, "ipopt.max_iter": 1500}
"""IPOPT options of every NLP here (a fresh dict is built from it for each solver)."""


TENSION_MARGIN = 2e-5
"""Margin (m/s^2) the polish keeps above the tension bound, so that the bound holds on the
DOP853 re-simulation between the RK4 samples (measured: 8e-6 below it without the margin
on the default problem; the margin costs about 2e-6 of the gain)."""


def _rhs(x, u, g):
    return ca.vertcat(x[1], (-2 * u * x[1] - g * ca.sin(x[0])) / x[2], u)


def _rk4_chain(x, u, dt, steps: int, g: float):
    """The RK4 states after each of ``steps`` steps of length dt (symbolic)."""
    out = []
    for _ in range(steps):
        k1 = _rhs(x, u, g)
        k2 = _rhs(x + dt / 2 * k1, u, g)
        k3 = _rhs(x + dt / 2 * k2, u, g)
        k4 = _rhs(x + dt * k3, u, g)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return out


def _path(case: Case, states) -> tuple[list, list, list]:
    """Tension and angle constraints on a list of symbolic states: (g, lbg, ubg)."""
    g, lbg, ubg = [], [], []
    for x in states:
        g.append(case.g * ca.cos(x[0]) + x[2] * x[1] ** 2)
        lbg.append(case.min_tension)
        ubg.append(math.inf)
        if math.isfinite(case.max_angle):
            g.append(x[0])
            lbg.append(-case.max_angle)
            ubg.append(case.max_angle)
    return g, lbg, ubg


def _state_bounds(case: Case) -> tuple[list, list]:
    theta = case.max_angle if math.isfinite(case.max_angle) else math.inf
    return [-theta, -math.inf, case.min_length], [theta, math.inf, case.max_length]


def _solver_ok(solver) -> tuple[bool, str, int]:
    stats = solver.stats()
    status = stats.get("return_status", "unknown")
    ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    return ok, status, int(stats.get("iter_count", -1))


@dataclass(frozen=True)
class MeshSolution:
    """One mesh optimum: u (N,) m/s, x (N+1, 3), gain E(T)/E(0) of the NLP, IPOPT status."""

    success: bool
    status: str
    iterations: int
    u: np.ndarray
    x: np.ndarray
    gain: float


class MeshNLP:
    """The multiple-shooting NLP of one case on N intervals, built once, solved per start.

    Parameters
    ----------
    case : Case
    intervals : int
        N, equal intervals of T/N seconds.
    substeps : int
        RK4 steps per interval (the taut cable and |theta| are imposed after each).
    """

    def __init__(self, case: Case, intervals: int, substeps: int = 2):
        self.case, self.n = case, intervals
        n, h = intervals, case.duration / intervals
        self.h = h
        X = ca.SX.sym("X", 3, n + 1)
        nu = 2 * n if case.has_budget else n
        U = ca.SX.sym("U", nu)
        u = U[:n] - U[n:] if case.has_budget else U
        g, lbg, ubg = [], [], []
        for k in range(n):
            sub = _rk4_chain(X[:, k], u[k], h / substeps, substeps, case.g)
            g.append(sub[-1] - X[:, k + 1])
            lbg += [0.0] * 3
            ubg += [0.0] * 3
            pg, pl, pu = _path(case, sub)
            g += pg
            lbg += pl
            ubg += pu
        if case.has_budget:
            g.append(h * ca.sum1(U))
            lbg.append(-math.inf)
            ubg.append(case.stroke)
        e0 = float(energy(case.x0, case.g))
        f = -energy(X[:, n], case.g, ca.cos) / e0
        self._solver = ca.nlpsol("mesh", "ipopt", {"x": ca.vertcat(ca.vec(X), U), "f": f,
                                                   "g": ca.vertcat(*g)}, dict(IPOPT))
        self._lbg, self._ubg = lbg, ubg
        lo, hi = _state_bounds(case)
        lbx = np.tile(lo, n + 1).astype(float)
        ubx = np.tile(hi, n + 1).astype(float)
        lbx[:3] = ubx[:3] = case.x0
        low, high = final_length_bounds(case)
        lbx[3 * n + 2], ubx[3 * n + 2] = low, high
        if case.has_budget:
            ulo, uhi = np.zeros(nu), np.r_[np.full(n, case.let), np.full(n, case.pull)]
        else:
            ulo, uhi = np.full(n, -case.pull), np.full(n, case.let)
        self._lbx, self._ubx = np.r_[lbx, ulo], np.r_[ubx, uhi]

    def solve(self, u: np.ndarray, x: np.ndarray) -> MeshSolution:
        """Solve from a start: u (N,) m/s and x (N+1, 3) on the nodes."""
        n = self.n
        if self.case.has_budget:
            uw = np.r_[np.maximum(u, 0), np.maximum(-u, 0)]
        else:
            uw = np.asarray(u, float)
        w0 = np.clip(np.r_[np.asarray(x, float).ravel(), uw], self._lbx, self._ubx)
        sol = self._solver(x0=w0, lbx=self._lbx, ubx=self._ubx, lbg=self._lbg,
                           ubg=self._ubg)
        ok, status, iters = _solver_ok(self._solver)
        w = np.asarray(sol["x"]).ravel()
        xs = w[: 3 * (n + 1)].reshape(n + 1, 3)
        us = w[3 * (n + 1):]
        if self.case.has_budget:
            us = us[:n] - us[n:]
        us = np.clip(us, -self.case.pull, self.case.let)
        return MeshSolution(ok, status, iters, us, xs, -float(sol["f"]))


@dataclass(frozen=True)
class Arc:
    """One arc of the polish: u (m/s, or nan when free), the sign of a free u, its planned
    duration (s), and whether it ends at a turning point (omega = 0 there)."""

    u: float
    sign: float
    duration: float
    turn_end: bool = False

    @property
    def free(self) -> bool:
        return math.isnan(self.u)


def _level(case: Case, v: float, tol: float) -> float:
    for level in (-case.pull, case.let, 0.0):
        if abs(v - level) <= tol:
            return level
    return math.nan


def arcs_from_mesh(case: Case, u: np.ndarray, h: float,
                   tol: float = 1e-3) -> tuple[list[Arc], np.ndarray]:
    """Merge the mesh intervals into arcs at a bound or at 0.

    A single interval at an intermediate value between two arcs at different levels is a
    switch that fell inside it: it is split between them keeping its cable travel. Longer
    runs of intermediate values stay, interval by interval, as arcs of free u. Returns
    the arcs and the start of each free arc's |u| (0 on the others).
    """
    scale = tol * (case.pull + case.let)
    levels = [_level(case, float(v), scale) for v in u]
    out: list[list] = []          # [u, sign, duration]
    k = 0
    while k < len(u):
        lv = levels[k]
        if not math.isnan(lv):
            if out and not math.isnan(out[-1][0]) and out[-1][0] == lv:
                out[-1][2] += h
            else:
                out.append([lv, 1.0, h, 0.0])
            k += 1
            continue
        run_end = k
        while run_end < len(u) and math.isnan(levels[run_end]):
            run_end += 1
        before = out[-1][0] if out else math.nan
        after = levels[run_end] if run_end < len(u) else math.nan
        if run_end - k == 1 and not math.isnan(before) and not math.isnan(after) \
                and before != after:
            f = float(np.clip((u[k] - after) / (before - after), 0.0, 1.0))
            out[-1][2] += f * h
            out.append([after, 1.0, (1 - f) * h, 0.0])
            k += 1
            continue
        for j in range(k, run_end):
            out.append([math.nan, 1.0 if u[j] >= 0 else -1.0, h, abs(float(u[j]))])
        k = run_end
    kept = [row for row in out if row[2] > 0]
    return [Arc(a, s, d) for a, s, d, _ in kept], np.array([row[3] for row in kept])


def _arc_u(arc: Arc, u_free: float | None = None) -> float:
    return (arc.sign * abs(u_free) if u_free is not None else 0.0) if arc.free else arc.u


def simulate_arcs(case: Case, u: np.ndarray, durations: np.ndarray, dt: float = 0.005):
    """RK4 roll-out of u[j] for durations[j]: the state at each arc's end (J+1, 3) and the
    fine trajectory of each arc (list of (t, x) arrays)."""
    x = case.x0
    ends, fine = [x], []
    for uj, dj in zip(u, durations, strict=False):
        steps = max(1, int(math.ceil(dj / dt)))
        ts, xs = [0.0], [x]
        for _ in range(steps):
            x = rk4(x, float(uj), dj / steps, case.g)
            xs.append(x)
            ts.append(ts[-1] + dj / steps)
        ends.append(x)
        fine.append((np.array(ts), np.array(xs)))
    return np.array(ends), fine


def cut_at_turns(case: Case, arcs: list[Arc], u_free: np.ndarray) -> tuple[list[Arc], np.ndarray]:
    """Cut every arc at its turning points (sign changes of omega on an RK4 roll-out)."""
    u = np.array([_arc_u(a, uf) for a, uf in zip(arcs, u_free, strict=False)])
    _, fine = simulate_arcs(case, u, np.array([a.duration for a in arcs]))
    out, free = [], []
    for arc, uf, (ts, xs) in zip(arcs, u_free, fine, strict=False):
        w = xs[:, 1]
        cuts = []
        for i in range(1, len(w)):
            if w[i - 1] != 0 and w[i - 1] * w[i] <= 0:
                cuts.append(ts[i - 1] + (ts[i] - ts[i - 1]) * w[i - 1] / (w[i - 1] - w[i]))
        start = 0.0
        for c in cuts:
            if c - start > 1e-9:
                out.append(Arc(arc.u, arc.sign, c - start, True))
                free.append(uf)
                start = c
        out.append(Arc(arc.u, arc.sign, arc.duration - start, arc.turn_end))
        free.append(uf)
    return out, np.array(free, float)


@dataclass(frozen=True)
class Polished:
    """A switching-time optimum: u (J,) m/s and durations (J,) s of its arcs, the NLP's
    gain E(T)/E(0) and IPOPT's status."""

    success: bool
    status: str
    u: np.ndarray
    durations: np.ndarray
    gain: float


def polish(case: Case, arcs: list[Arc], u_free: np.ndarray,
           steps_per_swing: int = 80) -> Polished:
    """Solve the switching-time NLP of these arcs (see the module docstring).

    Parameters
    ----------
    case : Case
    arcs : list of Arc
        The structure and the planned durations (the start).
    u_free : ndarray
        Start of the free arcs' |u| (m/s; ignored on arcs at a level).
    steps_per_swing : int
        RK4 steps per small-angle swing period at the arc's shortest cable.
    """
    J = len(arcs)
    u_nom = np.array([_arc_u(a, uf) for a, uf in zip(arcs, u_free, strict=False)])
    d_nom = np.array([a.duration for a in arcs])
    ends, _ = simulate_arcs(case, u_nom, d_nom)
    S = ca.SX.sym("S", 3, J + 1)
    D = ca.SX.sym("D", J)
    free_idx = [j for j, a in enumerate(arcs) if a.free]
    F = ca.SX.sym("F", len(free_idx))
    g, lbg, ubg = [], [], []
    lo, hi = _state_bounds(case)
    lbs, ubs = np.tile(lo, J + 1).astype(float), np.tile(hi, J + 1).astype(float)
    lbs[:3] = ubs[:3] = case.x0
    d_max = np.zeros(J)
    travel = 0
    for j, arc in enumerate(arcs):
        r_low = max(case.min_length, min(ends[j][2], ends[j + 1][2]))
        delta = swing_period(r_low, case.g) / steps_per_swing
        d_max[j] = 1.5 * arc.duration + 2 * delta
        m = max(2, int(math.ceil(d_max[j] / delta)))
        u = arc.sign * F[free_idx.index(j)] if arc.free else arc.u
        sub = _rk4_chain(S[:, j], u, D[j] / m, m, case.g)
        g.append(sub[-1] - S[:, j + 1])
        lbg += [0.0] * 3
        ubg += [0.0] * 3
        pg, pl, pu = _path(case, sub)
        pl = [b + TENSION_MARGIN if b == case.min_tension else b for b in pl]
        g, lbg, ubg = g + pg, lbg + pl, ubg + pu
        travel = travel + D[j] * (F[free_idx.index(j)] if arc.free else abs(arc.u))
        if arc.turn_end:
            lbs[3 * (j + 1) + 1] = ubs[3 * (j + 1) + 1] = 0.0
    g.append(ca.sum1(D))
    lbg.append(case.duration)
    ubg.append(case.duration)
    if case.has_budget:
        g.append(travel)
        lbg.append(-math.inf)
        ubg.append(case.stroke)
    low, high = final_length_bounds(case)
    lbs[3 * J + 2], ubs[3 * J + 2] = low, high
    f_hi = np.array([case.let if arcs[j].sign > 0 else case.pull for j in free_idx])
    lbx = np.r_[lbs, np.zeros(J), np.zeros(len(free_idx))]
    ubx = np.r_[ubs, d_max, f_hi]
    e0 = float(energy(case.x0, case.g))
    solver = ca.nlpsol("polish", "ipopt",
                       {"x": ca.vertcat(ca.vec(S), D, F), "g": ca.vertcat(*g),
                        "f": -energy(S[:, J], case.g, ca.cos) / e0}, dict(IPOPT))
    w0 = np.r_[ends.ravel(), d_nom, np.abs(u_free[free_idx]) if free_idx else []]
    sol = solver(x0=np.clip(w0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    ok, status, _ = _solver_ok(solver)
    w = np.asarray(sol["x"]).ravel()
    d = w[3 * (J + 1): 3 * (J + 1) + J]
    fv = w[3 * (J + 1) + J:]
    u_out = u_nom.copy()
    for i, j in enumerate(free_idx):
        u_out[j] = arcs[j].sign * fv[i]
    # IPOPT may leave a bound violated by its relaxation (~1e-8): the control handed on
    # (and checked) is the projected one.
    d = np.maximum(d, 0.0)
    d *= case.duration / d.sum()
    return Polished(ok, status, np.clip(u_out, -case.pull, case.let), d, -float(sol["f"]))


def merge_arcs(case: Case, u: np.ndarray, durations: np.ndarray,
               arcs: list[Arc]) -> tuple[list[Arc], np.ndarray]:
    """Arcs of a polished optimum for the next round: empty arcs dropped, neighbours at the
    same level merged (their turning cuts are found again by :func:`cut_at_turns`)."""
    out, free = [], []
    for uj, dj, arc in zip(u, durations, arcs, strict=False):
        if dj <= 1e-9:
            continue
        if not arc.free and out and not out[-1].free and out[-1].u == arc.u:
            out[-1] = Arc(arc.u, 1.0, out[-1].duration + dj)
            continue
        out.append(Arc(arc.u, arc.sign, dj))
        free.append(abs(uj))
    return out, np.array(free, float)
