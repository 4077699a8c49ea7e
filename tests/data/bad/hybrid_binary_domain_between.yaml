# expect: model.modes[1].domain: empty within the state and input bounds
model:
  inputs: [{name: u, type: binary}]
  modes:
    - name: noflap
      A: [[1, 1], [0, 1]]
      B: [[0], [0]]
      domain: {inputs: {max: 0.3}}
    - name: mid
      A: [[1, 0], [0, 0]]
      B: [[0], [0]]
      domain: {inputs: {min: 0.3, max: 0.7}}   # <-- here
    - name: flap
      A: [[1, 0], [0, 0]]
      B: [[0], [0]]
      f: [-9, -9]
      domain: {inputs: {min: 0.7}}
objective:
  norm: 1
  states: {weight: [[1, 0]]}
horizon: 3
parameters: {x1: [0, 400], x2: [-9, 10]}
