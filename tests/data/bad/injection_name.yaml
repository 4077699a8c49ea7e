# expect: model.states[0]: invalid name 'x"; import os'
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  states: ['x"; import os', x2]   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
