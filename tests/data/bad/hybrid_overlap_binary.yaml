# expect: model.modes[1].domain: overlaps mode 'noflap' at u = 0 (domains may share only boundaries)
model:
  inputs: [{name: u, type: binary}]
  modes:
    - name: noflap
      A: [[1, 1], [0, 1]]
      B: [[0], [0]]
      f: [0, 1]
      domain: {inputs: {max: 0}}
    - name: flap
      A: [[1, 0], [0, 0]]
      B: [[0], [0]]
      f: [-9, -9]
      domain: {inputs: {min: 0}}   # <-- here
objective:
  norm: 1
  states: {weight: [[1, 0]]}
horizon: 3
parameters: {x1: [0, 400], x2: [-9, 10]}
