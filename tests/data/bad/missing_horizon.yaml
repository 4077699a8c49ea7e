# expect: horizon: required
model:     # <-- here
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
parameters: {x1: [-5, 5], x2: [-5, 5]}
