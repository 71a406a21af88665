"""Benchmark (not a test): how well a damping optimum (``objective.kind = "min_energy"``) is
verified and certified, and why its certificate can be refused.

On the default pendulum damped (``study/examples/damping.toml``, 60 s):

- the optimum, :func:`ocp.solve.solve` end to end: the NLP's and DOP853's E(T)/E(0), their
  gap relative to E(T) and in units of E(0) (:func:`ocp.verify.gain_gap`), and DOP853's
  own spread over rtol 1e-9 to 1e-13 (is the integrator converged?);
- the certificate: agreement, checked and undetermined fractions (:mod:`ocp.certificate`);
- the conditioning: the singular values of the linearised map from the swing
  (theta, omega) at t = 0 to the swing at T, by central differences of DOP853 runs;
- the switching function on the first checked interval after ``PROBE_TIME``, three ways:
  the NLP's multipliers (the certificate), the adjoint of the control held fixed
  (:func:`ocp.certificate.certify_control`), and a DOP853 finite difference of
  E(T)/E(0) in that interval's speed (``dJ/du_k = -h_k sigma_k`` for the least energy).

- the switch sensitivities: DOP853 central differences of E(T)/E(0) in each switch time
  (``--arcs FILE`` gives them alone for a saved solution_arcs.csv, without a solve);
- the costates propagated along DOP853 (:mod:`ocp.adjoint`, the certificate's second
  opinion under ``min_energy``, here without the constraints' jumps and with lambda(T) =
  -dE/dx / E(0) at DOP853's final state: the control's own gradient) against DOP853
  central differences of E(T)/E(0) in one interval's speed, at ``PROPAGATION_PROBES``.

Then shallower damping problems (``OTHERS``, 30 s, 200 intervals): verified, agreement,
undetermined fraction.

Usage: ``python -m benchmarks.bench_damping [--skip-others]`` (about 3 minutes).
"""

from __future__ import annotations

import argparse
import time
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

from models.dynamics import angular_energy
from models.reference import simulate_piecewise_constant
from ocp.adjoint import propagated_costates, transition_matrices
from ocp.certificate import certify_control, switching_function
from ocp.declaration import declare
from ocp.problem import Collocation, Horizon, Pendulum, Problem
from ocp.result import OCPResult
from ocp.solve import solve
from ocp.verify import gain_gap
from study.config import load_config

DAMPING_CONFIG = Path(__file__).resolve().parents[1] / "study" / "examples" / "damping.toml"

RTOLS = (1e-9, 1e-10, 1e-11, 1e-12, 1e-13)
"""DOP853 tolerances of the convergence check."""

FINE_RTOL = 1e-13
"""DOP853's tolerance for the finite differences."""

STATE_STEP = 1e-8
"""Central-difference step in theta(0) (rad) and omega(0) (rad/s)."""

SPEED_STEP = 1e-8
"""Central-difference step in one interval's cable speed, m/s (E(T)/E(0) is strongly curved
in it: at 1e-5 m/s the quadratic term already dominates)."""

PROBE_TIME = 2.0
"""The switching function is compared on the first checked interval after this time, s."""

PROPAGATION_PROBES = (2.2, 22.3, 30.0, 45.0)
"""Times (s) at whose intervals the propagated switching function is compared."""

OTHERS = {
    "default pendulum, 30 s": Pendulum(),
    "r(0) = 5 m, theta(0) = 0.3 rad, 30 s": Pendulum(length=5.0, theta=0.3),
    "b = 0.02 1/s, k = 0.01 1/m, 30 s": Pendulum(damping=0.02, drag=0.01),
}
"""Shallower damping problems, each over 30 s on 200 intervals."""


def _final_ratio(problem: Problem, t: np.ndarray, u: np.ndarray, x0=None,
                 rtol: float = FINE_RTOL) -> tuple[float, np.ndarray]:
    """E(T)/E(0) and the final (theta, omega) of the control re-simulated by DOP853."""
    pend = problem.pendulum
    x0 = pend.initial_state if x0 is None else x0
    traj = simulate_piecewise_constant(t, u, x0, g=pend.g, rtol=rtol, damping=pend.damping,
                                       drag=pend.drag)
    ratio = angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1], pend.g) \
        / pend.initial_energy
    return float(ratio), np.array([traj.theta[-1], traj.omega[-1]])


def conditioning(result: OCPResult) -> np.ndarray:
    """Singular values of d(theta, omega)(T) / d(theta, omega)(0) along the result's
    control, by central differences of DOP853 runs."""
    x0 = np.asarray(result.problem.pendulum.initial_state, float)
    jacobian = np.zeros((2, 2))
    for column in range(2):
        step = np.zeros(3)
        step[column] = STATE_STEP
        ends = [_final_ratio(result.problem, result.t, result.u, x0 + sign * step)[1]
                for sign in (1, -1)]
        jacobian[:, column] = (ends[0] - ends[1]) / (2 * STATE_STEP)
    return np.linalg.svd(jacobian, compute_uv=False)


def switching_three_ways(result: OCPResult) -> dict:
    """sigma on the first checked interval after ``PROBE_TIME``: the NLP's, the fixed-control
    adjoint's and DOP853's finite difference."""
    cert = result.certificate
    t = cert.t
    mid = 0.5 * (t[:-1] + t[1:])
    u = result.u[np.clip(np.searchsorted(result.t, mid) - 1, 0, result.u.size - 1)]
    kept = np.diff(t) > 0
    nodes = np.concatenate([[True], kept])
    k = int(np.argmax(cert.checked & (t[:-1] >= PROBE_TIME)))
    h = t[k + 1] - t[k]
    fixed = certify_control(declare(result.problem), t[nodes], u[kept])
    k_fixed = int(np.searchsorted(t[nodes], t[k]))
    ratios = []
    for sign in (1, -1):
        moved = u.copy()
        moved[k] += sign * SPEED_STEP
        ratios.append(_final_ratio(result.problem, t[nodes], moved[kept])[0])
    return {"t": float(t[k]), "nlp": float(0.5 * (cert.sigma[k] + cert.sigma[k + 1])),
            "adjoint": float(0.5 * (fixed.sigma[k_fixed] + fixed.sigma[k_fixed + 1])),
            "dop853": float(-(ratios[0] - ratios[1]) / (2 * SPEED_STEP) / h),
            "adjoint_agreement": fixed.agreement}


def propagated_against_differences(result: OCPResult) -> list[tuple[float, float, float]]:
    """(t_k, the interval mean of the propagated sigma, -dE(T)/E(0)/du_k / h_k by DOP853
    central differences) on the interval holding each of ``PROPAGATION_PROBES``."""
    problem = result.problem
    pend = problem.pendulum
    keep = np.concatenate([[True], np.diff(result.t) > 0])
    t, u = result.t[keep], result.u[keep[1:]]
    transitions, (theta, omega, r) = transition_matrices(declare(problem), t, u, rtol=1e-12)
    terminal = -np.array([pend.g * r * np.sin(theta), r**2 * omega,
                          2 * pend.g * np.sin(theta / 2) ** 2 + r * omega**2]) \
        / pend.initial_energy
    lam = propagated_costates(transitions, terminal)
    states = simulate_piecewise_constant(t, u, pend.initial_state, g=pend.g, rtol=FINE_RTOL,
                                         damping=pend.damping, drag=pend.drag)
    sigma = switching_function(lam, states.omega, states.r)
    rows = []
    for probe in PROPAGATION_PROBES:
        k = int(np.searchsorted(t, probe, side="right")) - 1
        ratios = []
        for sign in (1, -1):
            moved = u.copy()
            moved[k] += sign * SPEED_STEP
            ratios.append(_final_ratio(problem, t, moved)[0])
        rows.append((float(t[k]), float(0.5 * (sigma[k] + sigma[k + 1])),
                     float(-(ratios[0] - ratios[1]) / (2 * SPEED_STEP) / (t[k + 1] - t[k]))))
    return rows


def report_solve(name: str, result: OCPResult, wall: float) -> None:
    """One solve's verification and certificate, printed."""
    cert = result.certificate
    print(f"{name}: {wall:.0f} s, success {result.success}, verified {result.verified}; "
          f"E(T)/E(0) NLP {result.gain:.8g}, DOP853 {result.resimulated_gain:.8g}; gap "
          f"{gain_gap(result.gain, result.resimulated_gain):.2e} of max(E(T), E(0)) "
          f"({abs(result.gain / result.resimulated_gain - 1):.2e} relative); largest "
          f"violation {result.verification.max_violation:.1e}")
    if cert is not None:
        print(f"  certificate: agreement {cert.agreement:.4f} on {cert.checked_fraction:.3f} "
              f"of the horizon, undetermined {cert.undetermined_fraction:.3f}, certified "
              f"{cert.certified}")


SWITCH_STEP = 1e-5
"""Central-difference step in a switch time, s."""


def switch_sensitivities(problem: Problem, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """dE(T)/E(0) / dt_k at every switch t_k of the control (u jumps there), 1/s, by
    central differences of DOP853 runs (rtol :data:`FINE_RTOL`): at a stationary point of
    the switching times these vanish, except as far as a bound active at T (the final
    length) holds them."""
    t, u = np.asarray(t, float), np.asarray(u, float)
    slopes = []
    for k in np.flatnonzero(np.abs(np.diff(u)) > 1e-9) + 1:
        later, sooner = t.copy(), t.copy()
        later[k] += SWITCH_STEP
        sooner[k] -= SWITCH_STEP
        slopes.append((_final_ratio(problem, later, u)[0] - _final_ratio(problem, sooner, u)[0])
                      / (2 * SWITCH_STEP))
    return np.array(slopes)


def report_arcs(problem: Problem, path: str) -> None:
    """The switch sensitivities of a solution_arcs.csv (no solve), printed."""
    arcs = np.genfromtxt(path, delimiter=",", names=True)
    t = np.append(arcs["start"], arcs["start"][-1] + arcs["duration"][-1])
    slopes = switch_sensitivities(problem, t, arcs["u"])
    print(f"{path}: E(T)/E(0) {_final_ratio(problem, t, arcs['u'])[0]:.6g}; largest "
          f"|dE(T)/E(0) / dt_k| over its {slopes.size} switches {np.max(np.abs(slopes)):.3g} 1/s")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--skip-others", action="store_true",
                        help="only the default pendulum damped over 60 s")
    parser.add_argument("--arcs", help="only the switch sensitivities of this "
                        "solution_arcs.csv of the damping problem (no solve)")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")  # a failed solve is printed, not warned about
    problem, method = load_config(DAMPING_CONFIG)
    if args.arcs:
        report_arcs(problem, args.arcs)
        return 0
    started = time.perf_counter()
    result = solve(problem, method)
    report_solve("default pendulum damped, 60 s", result, time.perf_counter() - started)
    gains = [_final_ratio(problem, result.t, result.u, rtol=rtol)[0] for rtol in RTOLS]
    print(f"  DOP853 over rtol {RTOLS[0]:g}..{RTOLS[-1]:g}: E(T)/E(0) from {min(gains):.10g} "
          f"to {max(gains):.10g} (spread {max(gains) - min(gains):.1e})")
    print(f"  singular values of d(theta, omega)(T)/d(theta, omega)(0): "
          f"{', '.join(f'{s:.4g}' for s in conditioning(result))}")
    print(f"  largest |dE(T)/E(0) / dt_k| over the switches (DOP853 differences): "
          f"{np.max(np.abs(switch_sensitivities(problem, result.t, result.u))):.3g} 1/s")
    sigma = switching_three_ways(result)
    print(f"  sigma at t = {sigma['t']:.3f} s: NLP multipliers {sigma['nlp']:.3e}, fixed-control "
          f"adjoint {sigma['adjoint']:.3e}, DOP853 finite difference {sigma['dop853']:.3e}; "
          f"the fixed-control adjoint's own agreement {sigma['adjoint_agreement']:.3f}")
    for at, propagated, difference in propagated_against_differences(result):
        print(f"  sigma at t = {at:.3f} s: propagated along DOP853 {propagated:.4e}, DOP853 "
              f"difference {difference:.4e}")
    if not args.skip_others:
        for name, pendulum in OTHERS.items():
            other = replace(problem, pendulum=pendulum, horizon=Horizon(30.0))
            started = time.perf_counter()
            report_solve(name, solve(other, Collocation(intervals=200)),
                         time.perf_counter() - started)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
