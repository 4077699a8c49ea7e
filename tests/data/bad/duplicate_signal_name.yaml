# expect: model.states[1]: duplicate name 'x'
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  states: [x, x]     # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x: [-5, 5]}
