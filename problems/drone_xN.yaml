# Ar.Drone yaw controller with the state bounded at the terminal step too.
#
# Identical to drone.yaml except that |ψ̇_k| ≤ 2 and |ψ_k| ≤ π hold for
# k = 1..N (drone.yaml: k = 1..N-1).  The extra rows on x_N give about 700
# critical regions (drone.yaml: about 270): the offline-speed benchmark
# (benchmarks/solve.py) and the PPOPT comparison problem.
#
# Continuous-time yaw dynamics  ψ̈ = K1·u − K2·ψ̇,  discretised with forward
# Euler at Ts = 0.02 s.  State x = [ψ̇, ψ], input u (normalised yaw command).
#
# Cost (no terminal cost):
#   Σ_{k=0}^{N-1} (y_k − r)' Qy (y_k − r) + Δu_k' Qu Δu_k,   y = x,  Δu_k = u_k − u_{k−1}
# with a free reference r (part of θ), Qy = diag(500, 2000), Qu = 1, N = 5.
#
# Every numeric entry may be a number or a string expression using
# pi, e, inf, N (the horizon) and the constants below; only + - * / ** and
# parentheses are allowed.

name: drone_xN                    # [A-Za-z_][A-Za-z0-9_]*; default: the file stem
description: "Ar.Drone yaw, Δu tracking MPC, state bounds on x_1..x_N (terminal step included)"

constants:                        # usable in every numeric entry below
  K1: 92.880                      # input gain  [rad/s² per unit u]
  K2: 3.717                       # yaw-rate damping [1/s]
  Ts: 0.02                        # sampling time [s]

model:                            # x⁺ = A x + B u (+ f),  y = C x + D u
  sampling_time: Ts
  A: [["1 - K2*Ts", 0],
      [Ts,          1]]
  B: [["K1*Ts"],
      [0]]
  # C omitted: identity (y = x).  D omitted: zeros.  f omitted: zeros.
  states:                         # names (identifiers) and optional units
    - {name: psi_dot, unit: rad/s}
    - {name: psi, unit: rad}
  inputs: [u]
  outputs:
    - {name: psi_dot, unit: rad/s}
    - {name: psi, unit: rad}

constraints:
  # |ψ̇_k| ≤ 2, |ψ_k| ≤ π for k = 1..N, the terminal state included
  # (the default steps for states, written out; drone.yaml stops at N-1)
  states:  {min: [-2, -pi], max: [2, pi], steps: [1, N]}
  # |u_k| ≤ 1 for k = 0..N-1 (the default steps for inputs)
  inputs:  {min: [-1], max: [1]}
  # |Δu_k| ≤ 0.005 for k = 0..N-1, Δu_0 = u_0 − u_prev.  Giving delta_u
  # (here or in the objective) makes this a Δu formulation: u_prev joins θ.
  delta_u: {min: [-0.005], max: [0.005]}

objective:
  norm: 2                         # 2: quadratic cost (1 and inf: linear costs)
  outputs:                        # Σ_{k=0}^{N-1} (y_k − r)' Qy (y_k − r)
    weight: [[500, 0],
             [0, 2000]]           # also accepted: [500, 2000] (diagonal) or a scalar (× I)
    reference: free               # r is a parameter: psi_dot_ref, psi_ref
  delta_u:                        # Σ_{k=0}^{N-1} Δu_k' Qu Δu_k
    weight: [[1]]
  terminal: none                  # no terminal cost (lqr | none | {weight: ...})

horizon: 5

# θ = [psi_dot, psi, u_prev, psi_dot_ref, psi_ref]: x_0, then the previous
# input, then the free references.  Every parameter needs a finite box.
parameters:
  psi_dot:     [-2, 2]
  psi:         [-pi, pi]
  u_prev:      [-1, 1]
  psi_dot_ref: [-2, 2]
  psi_ref:     [-pi, pi]
