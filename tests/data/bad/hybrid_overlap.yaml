# expect: model.modes[1].domain: overlaps mode 'left' (domains may share only boundaries)
model:
  modes:
    - name: left
      A: [[0.5]]
      B: [[1]]
      domain: {states: {max: 1}}
    - name: right
      A: [[0.8]]
      B: [[1]]
      domain: {states: {min: 0}}   # <-- here
constraints:
  states: {min: -5, max: 5}
  inputs: {min: -1, max: 1}
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5]}
