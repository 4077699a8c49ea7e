# expect: horizon: expected a positive integer, got a boolean (true)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: true    # <-- here
parameters: {x1: [-5, 5], x2: [-5, 5]}
