# expect: model.B: expected 2×1, got 3×1
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1], [0]]   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
