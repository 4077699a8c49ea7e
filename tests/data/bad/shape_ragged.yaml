# expect: model.A[1]: row 1 has 1 entries, row 0 has 2
model:
  A:
    - [1, 1]
    - [0]        # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
