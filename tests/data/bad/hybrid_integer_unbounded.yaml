# expect: constraints.inputs: integer input 'n' needs finite min and max
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  inputs:
    - {name: n, type: integer}   # <-- here
objective:
  norm: 1
  states: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
