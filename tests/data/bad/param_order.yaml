# expect: parameters.x1: lower bound 5 > upper bound -5
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters:
  x1: [5, -5]    # <-- here
  x2: [-5, 5]
