# expect: model.B[1][0]: expected a number, got a list
model:
  A: [[1, 1], [0, 1]]
  B:
    - [0.5]
    - [[1]]      # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
