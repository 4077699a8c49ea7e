# expect: model.inputs[0].type: expected one of continuous, binary, integer, got 'binery'; did you mean 'binary'?
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
  inputs:
    - name: u
      type: binery   # <-- here
objective:
  norm: 1
  states: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
