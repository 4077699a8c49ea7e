# expect: constraints.inputs: binary input 'u' can be neither 0 nor 1 within its bounds [0.2, 0.8]
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  inputs: [{name: u, type: binary}]
constraints:
  inputs: {min: 0.2, max: 0.8}   # <-- here
objective:
  norm: 1
  states: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
