# expect: objective.states.weight: expected an m×2 matrix (any number of rows m), got 2×3
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  norm: inf
  states:
    weight: [[1, 0, 0], [0, 1, 0]]   # <-- here
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
