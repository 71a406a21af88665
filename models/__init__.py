"""Physics of the radially driven, lengthening pendulum (no optimisation, no plotting).

The names in ``__all__`` are the public interface; each lives in one of the modules below
and is imported from it on first use (:mod:`models.exports`), so that importing
``models`` (or one of its modules) stays cheap.

Modules
-------
dynamics   : the equations of motion, written once as CasADi SX, and energies.
checks     : input validation helpers shared by every entry point.
reference  : the reference adaptive integrator (scipy DOP853) with event location.
dop853     : scipy's DOP853 steps compiled (numba) for piecewise-constant controls.
fastsim    : the fast fixed-step RK4 batch simulator (numba), with events.
fastmap    : final states of switched runs by sixth-order steps aligned with the switches.
rk6        : Butcher's sixth-order Runge-Kutta step for the pendulum's equation.
exact      : the exact small-angle solution under uniform lengthening (Bessel functions).
heuristic  : the paper's phase-timed impulse heuristic and its energy map.
closed_loop : a rig in closed loop (noisy sampled angle, delayed winch, losses), its DOP853 replay.
paper      : the paper's scenarios (figs. 2-8).
phase      : the quarter phase of a trajectory; arc phases of a forcing.
spectrum   : dominant modulation of r(t); swing frequency.
mathieu    : Floquet multipliers and tongues of the canonical Mathieu equation.
hill       : the pendulum's exact small-angle Hill equation, and its map onto Mathieu's.
floquet    : the shared monodromy kernel (numba Magnus integrator) and a DOP853 reference.
swing      : the swing's frequency at finite amplitude; forcings placed against it.
finite_amplitude : tongues of the exact pendulum at a finite swing amplitude.
charts     : the stability charts, tongue boundaries and placed forcings as tables.
linear     : the constant-length small-angle model as a python-control StateSpace.
poe        : Poe's scythe at full scale: the days-long descent.
slowflow   : per-swing gain tables and the slow-flow prediction of a slow descent.

The equations and conventions are written out in docs/MODEL.md.
"""

from models.exports import lazy_exports
from models.version import package_version

__version__ = package_version()

_EXPORTS = {
    "models.checks": ("InputError",),
    # dynamics and energies
    "models.dynamics": ("G", "pendulum_rhs", "winch_rhs", "angular_energy",
                        "amplitude_from_energy", "total_energy", "tension", "power_balance",
                        "cartesian", "small_angle_frequency"),
    # simulators
    "models.reference": ("Trajectory", "simulate_reference", "simulate_piecewise_constant"),
    "models.dop853": ("simulate_piecewise_constant_fast",),
    "models.fastsim": ("BatchResult", "simulate_batch", "simulate_constant_speed"),
    "models.exact": ("bessel_uniform_lengthening",),
    "models.poe": ("PoeScenario", "simulate_poe"),
    # the paper's impulse heuristic
    "models.heuristic": ("simulate_heuristic", "simulate_heuristic_reference", "energy_map"),
    # a rig in closed loop
    "models.closed_loop": ("Rig", "ScheduleLaw", "PhaseLaw", "ImpulseLaw",
                           "simulate_closed_loop", "replay_arcs"),
    # phases and spectra
    "models.phase": ("quarter_phase", "arc_phases"),
    "models.spectrum": ("dominant_modulation", "swing_frequency"),
    # Mathieu, Hill and Floquet
    "models.mathieu": ("monodromy_trace", "monodromy_matrix", "floquet_multipliers",
                       "is_stable", "characteristic_value"),
    "models.hill": ("hill_to_mathieu", "mathieu_to_hill", "hill_trace", "hill_multipliers",
                    "hill_is_stable", "hill_boundary", "first_order_boundary",
                    "place_forcing"),
    "models.charts": ("hill_chart", "hill_tongues", "mathieu_chart", "boundary_frame"),
    "models.floquet": ("monodromy_ivp", "multipliers_from_trace"),
    "models.linear": ("constant_length_model", "natural_frequency"),
    # finite amplitude
    "models.swing": ("swing_frequency_ratio", "place_forcing_at_swing"),
    "models.finite_amplitude": ("finite_amplitude_chart",),
}

__all__ = ["__version__", *(name for names in _EXPORTS.values() for name in names)]

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
