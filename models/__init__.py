"""Physics of the radially driven, lengthening pendulum (no optimisation in here).

Modules
-------
dynamics   : the equations of motion, written once as CasADi SX, and energies.
checks     : input validation helpers shared by every entry point.
reference  : the reference adaptive integrator (scipy DOP853) with event location.
"""
