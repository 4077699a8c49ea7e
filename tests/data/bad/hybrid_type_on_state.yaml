# expect: model.states[0].type: expected one of continuous, integer, got 'binary'
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  states:
    - {name: p, type: binary}   # <-- here
    - v
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {p: [-5, 5], v: [-5, 5]}
