# expect: objective.terminal: lqr needs objective.states
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  outputs: {weight: 1}
  inputs: {weight: 1}
  terminal: lqr    # <-- here
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
