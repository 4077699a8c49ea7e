# expect: model.modes[1].C: required: model.modes[0] gives C; give C in every mode or in none
model:
  modes:
    - {A: [[1, 1], [0, 1]], B: [[0.5], [1]], C: [[1, 0]], domain: {states: {max: [0, inf]}}}
    - {A: [[1, 0], [0, 1]], B: [[0.5], [1]], domain: {states: {min: [0, -inf]}}}   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
