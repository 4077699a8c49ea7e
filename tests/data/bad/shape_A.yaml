# expect: model.A: expected a square matrix, got 2×3
model:
  A: [[1, 1, 0], [0, 1, 0]]   # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
