# expect: model.A[0][1]: NaN is not allowed
model:
  A: [[1, .nan], [0, 1]]   # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
