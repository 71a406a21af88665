"""Physics of the radially driven, lengthening pendulum (no optimisation, no plotting).

The names below are the public interface; each lives in the module named beside it.

Modules
-------
dynamics   : the equations of motion, written once as CasADi SX, and energies.
checks     : input validation helpers shared by every entry point.
reference  : the reference adaptive integrator (scipy DOP853) with event location.
fastsim    : the fast fixed-step RK4 batch simulator (numba), with events.
fastmap    : final states of switched runs by sixth-order steps aligned with the switches.
rk6        : Butcher's sixth-order Runge-Kutta step for the pendulum's equation.
exact      : the exact small-angle solution under uniform lengthening (Bessel functions).
heuristic  : the paper's phase-timed impulse heuristic and its energy map.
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

from models.charts import boundary_frame, hill_chart, hill_tongues, mathieu_chart
from models.checks import InputError
from models.dynamics import (
    G,
    amplitude_from_energy,
    angular_energy,
    cartesian,
    pendulum_rhs,
    small_angle_frequency,
    tension,
    total_energy,
)
from models.exact import bessel_uniform_lengthening
from models.fastsim import BatchResult, simulate_batch, simulate_constant_speed
from models.finite_amplitude import finite_amplitude_chart
from models.floquet import monodromy_ivp, multipliers_from_trace
from models.heuristic import energy_map, simulate_heuristic, simulate_heuristic_reference
from models.hill import (
    first_order_boundary,
    hill_boundary,
    hill_is_stable,
    hill_multipliers,
    hill_to_mathieu,
    hill_trace,
    mathieu_to_hill,
    place_forcing,
)
from models.linear import constant_length_model, natural_frequency
from models.mathieu import (
    characteristic_value,
    floquet_multipliers,
    is_stable,
    monodromy_matrix,
    monodromy_trace,
)
from models.phase import arc_phases, quarter_phase
from models.poe import PoeScenario, simulate_poe
from models.reference import Trajectory, simulate_piecewise_constant, simulate_reference
from models.spectrum import dominant_modulation, swing_frequency
from models.swing import place_forcing_at_swing, swing_frequency_ratio
from models.version import package_version

__version__ = package_version()

__all__ = [
    "__version__",
    "InputError",
    # dynamics and energies
    "G", "pendulum_rhs", "angular_energy", "amplitude_from_energy", "total_energy",
    "tension", "cartesian", "small_angle_frequency",
    # simulators
    "Trajectory", "simulate_reference", "simulate_piecewise_constant", "BatchResult",
    "simulate_batch", "simulate_constant_speed", "bessel_uniform_lengthening", "PoeScenario",
    "simulate_poe",
    # the paper's impulse heuristic
    "simulate_heuristic", "simulate_heuristic_reference", "energy_map",
    # phases and spectra
    "quarter_phase", "arc_phases", "dominant_modulation", "swing_frequency",
    # Mathieu, Hill and Floquet
    "monodromy_trace", "monodromy_matrix", "floquet_multipliers", "is_stable",
    "characteristic_value", "hill_to_mathieu", "mathieu_to_hill", "hill_trace",
    "hill_multipliers", "hill_is_stable", "hill_boundary", "first_order_boundary",
    "hill_chart", "hill_tongues", "mathieu_chart", "boundary_frame", "place_forcing",
    "monodromy_ivp", "multipliers_from_trace", "constant_length_model", "natural_frequency",
    # finite amplitude
    "swing_frequency_ratio", "place_forcing_at_swing", "finite_amplitude_chart",
]
