"""Place your own forcings on the pendulum's small-angle stability chart, in one call.

Each forcing is a length history r(t): an OCP optimum, a run of the paper's heuristic, or
any array you have. ``study.chart`` finds each one's dominant modulation (Ω/ω0, ε) and draws
it on the exact Hill chart (docs/MODEL.md, §4).

    python examples/chart_with_forcings.py    # writes chart.png in the current folder
"""

import numpy as np

import ocp
import study
from models import simulate_heuristic

problem = ocp.Problem(ocp.Pendulum(length=10.0, theta=0.2), ocp.Limits(stroke=4.0),
                      ocp.Horizon(duration=20.0))
optimum = ocp.solve(problem, ocp.Collocation(intervals=100))
heuristic = simulate_heuristic([0.2, 0.0, 10.0], 20.0, p_pull=0.05, p_let=0.95)
t = np.linspace(0.0, 20.0, 2001)
pumping = 10.0 * (1.0 + 0.05 * np.cos(2.0 * np.sqrt(9.81 / 10.0) * t))  # Ω = 2 ω0, ε = 0.05

figure = study.chart({"OCP optimum, 4 m budget": optimum,
                    "heuristic (0.05, 0.95)": heuristic,
                    "r = L(1 + 0.05 cos 2ω0 t)": (t, pumping)}, length=10.0)
figure.savefig("chart.png")
print(study.place_forcings({"OCP optimum": optimum, "heuristic": heuristic}))
