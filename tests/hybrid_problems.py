"""Hybrid problems built directly with the data model (no YAML), shared by tests."""

import itertools
import math

import numpy as np

from empc_cli.problem import (Bounds, Constraints, Mode, Objective, Parameter, Penalty, Problem, PWAModel,
                              StepRange)


def flappy(N: int = 5, p_range=(0.0, 400.0), ref_range=(50.0, 350.0)) -> Problem:
    """The paper's Flappy Bird MPC: two modes, binary flap input, Σ_{k<N} |p_k − p_ref|."""
    Z = np.zeros((2, 1))
    C, D = np.array([[1.0, 0.0]]), np.zeros((1, 1))
    noflap = Mode(np.array([[1.0, 1.0], [0.0, 1.0]]), Z, np.array([0.0, 1.0]), C, D,
                  np.zeros((1, 2)), np.array([[1.0]]), np.array([0.5]), "noflap")
    flap = Mode(np.array([[1.0, 0.0], [0.0, 0.0]]), Z, np.array([-9.0, -9.0]), C, D,
                np.zeros((1, 2)), np.array([[-1.0]]), np.array([-0.5]), "flap")
    model = PWAModel((noflap, flap), None, ("p", "v"), ("u",), ("p",))
    objective = Objective(norm=1, outputs=Penalty(np.array([[1.0]]), StepRange(0, N - 1), np.zeros(1), free=True))
    params = (Parameter("p", *p_range, "state", 0, "states"), Parameter("v", -9.0, 10.0, "state", 1, "states"),
              Parameter("p_ref", *ref_range, "reference", 0, "outputs"))
    cons = Constraints(inputs=Bounds(np.zeros(1), np.ones(1), StepRange(0, N - 1)))
    return Problem("flappy", model, cons, objective, N, params, input_kinds=("binary",))


def brute_force(problem, theta):
    """(optimal cost, optimal sequences) by enumerating every binary input sequence."""
    from empc_solver_pyomo import trajectory_cost_and_violation

    best, arg = math.inf, []
    for bits in itertools.product((0.0, 1.0), repeat=problem.horizon):
        U = np.array(bits).reshape(-1, 1)
        J, viol = trajectory_cost_and_violation(problem, theta, U)
        if viol <= 1e-9:
            if J < best - 1e-9:
                best, arg = J, [bits]
            elif abs(J - best) <= 1e-9:
                arg.append(bits)
    return best, arg
