"""Build an optimal-forcing problem in Python, solve it, get a DataFrame and plot it.

The same example as README.md's "Use from Python" (a test runs both). A short horizon and a
coarse mesh, so it runs in seconds; the problem and its keys are in docs/MODEL.md, §3.

    python examples/solve_in_python.py        # writes optimum.png in the current folder
"""

from ocp import Collocation, Horizon, Limits, Pendulum, Problem, solve

problem = Problem(Pendulum(length=10.0, theta=0.2),                   # r(0) = 10 m, θ(0) = 0.2 rad
                  Limits(pull_speed=0.4, let_speed=0.8, stroke=4.0),  # m/s; ∫|u| dt ≤ 4 m
                  Horizon(duration=20.0))                             # T = 20 s
result = solve(problem, Collocation(intervals=100))
print(f"E(T)/E(0) = {result.resimulated_gain:.4f} (re-simulated), verified: {result.verified}")
frame = result.to_frame()                                             # t, theta, omega, r, u
print(frame.head())
figure = result.plot()                                                # a matplotlib Figure
figure.savefig("optimum.png")
