# Double integrator with an ∞-norm (linear) cost: an mpLP benchmark.
#
#   x⁺ = [[1, 1], [0, 1]] x + [[0.5], [1]] u
#   min  Σ_{k=1}^{N} ‖x_k‖∞ + Σ_{k=0}^{N-1} ‖u_k‖∞
#   s.t. |u_k| ≤ 1 (k = 0..N-1),  |x_k|∞ ≤ 5 (k = 1..N)
# with N = 5 and θ = x_0 = [x1, x2] ∈ [-5, 5]².
#
# With `norm: inf` every penalty term is ‖W (v_k − r)‖∞ of its own signal at
# its own step — the norm applies PER TERM, so the stage cost is
# ‖x_k‖∞ + ‖u_k‖∞, not ‖(x_k, u_k)‖∞. For the scalar input ‖u_k‖∞ = |u_k|.
# W may be any m×n matrix (n the signal size): a flat list is a diagonal, a
# scalar a multiple of the identity. No terminal cost (terminal: lqr needs
# norm 2; give {weight: P}, an m×2 matrix, for a terminal ‖P x_N‖∞).

name: double_integrator_inf
description: "Double integrator x+ = [[1,1],[0,1]]x + [[0.5],[1]]u, inf-norm cost, N = 5"

model:
  A: [[1, 1],
      [0, 1]]
  B: [[0.5],
      [1]]
  inputs: [u]                     # states default to x1, x2

constraints:
  states: {min: -5, max: 5}       # |x_k|∞ ≤ 5, default steps [1, N]
  inputs: {min: -1, max: 1}       # |u_k| ≤ 1, default steps [0, N-1]

objective:
  norm: inf                       # also accepted: "inf", infinity, .inf
  states:
    weight: [[1, 0],
             [0, 1]]              # ‖I x_k‖∞
    steps: [1, N]                 # k = 1..N (x_0 is given, so it is not penalised)
  inputs:
    weight: 1                     # ‖u_k‖∞ = |u_k|, default steps [0, N-1]
  terminal: none

horizon: 5

parameters:                       # θ = x_0
  x1: [-5, 5]
  x2: [-5, 5]
