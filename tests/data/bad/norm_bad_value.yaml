# expect: objective.norm: expected 2 (quadratic cost), 1 or inf (linear cost), got 'l1'
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  norm: l1   # <-- here
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
