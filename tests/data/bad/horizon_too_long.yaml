# expect: horizon: at most 200, got 1000
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 1000    # <-- here
parameters: {x1: [-5, 5], x2: [-5, 5]}
