# expect: model.A: duplicate key (first given on line 3)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  A: [[1, 0], [0, 1]]   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
