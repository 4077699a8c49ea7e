# expect: constraints.inputs.min[0]: min 2 > max 1
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
constraints:
  inputs:
    min: [2]     # <-- here
    max: [1]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
