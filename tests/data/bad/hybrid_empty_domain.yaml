# expect: model.modes[1].domain: empty within the state and input bounds
model:
  modes:
    - name: left
      A: [[0.5]]
      B: [[1]]
      domain: {states: {max: 0}}
    - name: right
      A: [[0.8]]
      B: [[1]]
      domain: {states: {min: 0}, polytopes: [{states: [[1]], inputs: [[1]], rhs: -20}]}   # <-- here
constraints:
  states: {min: -5, max: 5}
  inputs: {min: -1, max: 1}
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5]}
