# expect: objective.terminal: the discrete Riccati equation has no stabilising solution
model:
  A: [[2, 0], [0, 1]]
  B: [[0], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
  terminal: lqr    # <-- here
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
