# expect: objective.terminal: lqr needs an LTI model
model:
  modes:
    - {A: [[1, 1], [0, 1]], B: [[0.5], [1]], domain: {states: {max: [0, inf]}}}
    - {A: [[1, 0], [0, 1]], B: [[0.5], [1]], domain: {states: {min: [0, -inf]}}}
objective:
  states: {weight: 1}
  inputs: {weight: 1}
  terminal: lqr   # <-- here
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
