# expect: anchors and aliases are not allowed
model:
  A: &a [[1, 1], [0, 1]]   # <-- here
  B: [[0.5], [1]]
  C: *a
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
