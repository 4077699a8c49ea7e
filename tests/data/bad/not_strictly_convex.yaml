# expect: objective.delta_u.weight: must be positive definite (the QP needs a strictly convex cost)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  delta_u: {weight: 0}   # <-- here
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5], u1_prev: [-1, 1]}
