# expect: model.B: required
model:         # <-- here
  A: [[1, 1], [0, 1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
