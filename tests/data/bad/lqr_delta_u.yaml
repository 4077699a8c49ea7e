# expect: objective.terminal: terminal: lqr is not supported with delta_u (give a weight)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  delta_u: {weight: 1}
  terminal: lqr    # <-- here
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5], u1_prev: [-1, 1]}
