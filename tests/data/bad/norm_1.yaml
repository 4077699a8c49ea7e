# expect: objective.norm: norm 1 is not supported yet (only 2)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  norm: 1    # <-- here
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
