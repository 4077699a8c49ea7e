# expect: objective.norm: expected 2 (quadratic cost), 1 or inf (linear cost), got a huge integer
name: hostile_pwa
model:
  states: [p, v]
  inputs: [{name: u, type: binary}]
  outputs: [p]
  modes:
    - name: fall
      A: [[1, 1], [0, 1]]
      B: [[0], [0]]
      f: [0, 1]
      C: [[1, 0]]
      domain: {inputs: {max: 0.5}}
    - name: flap
      A: [[1, 0], [0, 0]]
      B: [[0], [0]]
      f: [-9, -9]
      C: [[1, 0]]
      domain: {inputs: {min: 0.5}}
objective:
  norm: 9999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999999   # <-- here
  outputs: {weight: 1, reference: free}
horizon: 2
parameters:
  p: [0, 400]
  v: [-9, 10]
  p_ref: [50, 350]
