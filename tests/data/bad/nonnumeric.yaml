# expect: model.A[1][0]: expected a number, got 'abc'
model:
  A: [[1, 1],
      [abc, 1]]   # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
