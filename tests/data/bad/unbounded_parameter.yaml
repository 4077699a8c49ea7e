# expect: parameters.x2: bounds must be finite
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters:
  x1: [-5, 5]
  x2: [-inf, 5]   # <-- here
