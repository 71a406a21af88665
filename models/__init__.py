"""Physics of the radially driven, lengthening pendulum (no optimisation in here).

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
charts     : the stability charts, boundaries and placed forcings as tables.
linear     : the constant-length small-angle model as a python-control StateSpace.
"""
