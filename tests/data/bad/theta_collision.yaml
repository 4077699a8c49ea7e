# expect: model.inputs[0]: parameter name 'u_prev' is used twice in θ
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  states: [x, u_prev]
  inputs: [u]     # <-- here
objective:
  states: {weight: 1}
  delta_u: {weight: 1}
horizon: 10
parameters: {x: [-5, 5], u_prev: [-5, 5]}
