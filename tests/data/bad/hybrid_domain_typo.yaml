# expect: model.modes[0].domain.input: unknown key; did you mean 'inputs'?
model:
  inputs: [{name: u, type: binary}]
  modes:
    - name: noflap
      A: [[1, 1], [0, 1]]
      B: [[0], [0]]
      f: [0, 1]
      domain:
        input: {max: 0.5}   # <-- here
    - name: flap
      A: [[1, 0], [0, 0]]
      B: [[0], [0]]
      f: [-9, -9]
      domain: {inputs: {min: 0.5}}
objective:
  norm: 1
  states: {weight: [[1, 0]]}
horizon: 3
parameters: {x1: [0, 400], x2: [-9, 10]}
