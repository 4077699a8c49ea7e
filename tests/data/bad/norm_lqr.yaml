# expect: objective.terminal: lqr needs norm 2
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  norm: 1
  states: {weight: 1}
  inputs: {weight: 1}
  terminal: lqr   # <-- here
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
