# Double integrator, the classic explicit-MPC benchmark (regulation to 0).
#
#   x⁺ = [[1, 1], [0, 1]] x + [[0.5], [1]] u
#   min  Σ_{k=0}^{N-1} (x_k' Q x_k + u_k' R u_k) + x_N' P x_N
#   s.t. |u_k| ≤ 1 (k = 0..N-1),  |x_k|∞ ≤ 5 (k = 1..N)
# with Q = I, R = 1, P the LQR (discrete Riccati) solution and N = 10.
# θ = x_0 = [x1, x2] ∈ [-5, 5]².

name: double_integrator
description: "Double integrator x+ = [[1,1],[0,1]]x + [[0.5],[1]]u, LQR terminal cost"

model:
  A: [[1, 1],
      [0, 1]]
  B: [[0.5],
      [1]]
  # states default to x1, x2; C defaults to I, so the outputs are the states.
  inputs: [u]

constraints:
  states: {min: -5, max: 5}       # a scalar applies to every component; default steps [1, N]
  inputs: {min: [-1], max: [1]}   # default steps [0, N-1]

objective:
  states: {weight: 1}             # Q = 1·I (a scalar means a multiple of the identity)
  inputs: {weight: 1}             # R = 1
  terminal: lqr                   # P = solve_discrete_are(A, B, Q, R)

horizon: 10

parameters:                       # θ = x_0
  x1: [-5, 5]
  x2: [-5, 5]
