# expect: objective.terminal.weight: expected an m×2 matrix (any number of rows m), got 1×3
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  norm: 1
  states: {weight: 1}
  inputs: {weight: 1}
  terminal:
    weight: [[1, 2, 3]]   # <-- here
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
