# expect: model.modes: the mode domains do not cover the state and input bounds: no mode applies at x1 = 0, u1 = 0
model:
  modes:   # <-- here
    - name: left
      A: [[0.5]]
      B: [[1]]
      domain: {states: {max: -1}}
    - name: right
      A: [[0.8]]
      B: [[1]]
      domain: {states: {min: 1}}
constraints:
  states: {min: -5, max: 5}
  inputs: {min: -1, max: 1}
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5]}
