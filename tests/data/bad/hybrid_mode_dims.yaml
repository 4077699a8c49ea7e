# expect: model.modes[1].A: expected 2×2, got 3×3
model:
  modes:
    - name: a
      A: [[1, 1], [0, 1]]
      B: [[0.5], [1]]
      domain: {states: {max: [0, inf]}}
    - name: b
      A: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]   # <-- here
      B: [[0.5], [1], [0]]
      domain: {states: {min: [0, -inf]}}
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 3
parameters: {x1: [-5, 5], x2: [-5, 5]}
