# expect: parameters: missing bounds for 'psi_ref'
model:
  A: [[1, 0.02], [0, 1]]
  B: [[0], [0.1]]
  states: [psi_dot, psi]
  inputs: [u]
constraints:
  delta_u: {min: -0.1, max: 0.1}
objective:
  outputs: {weight: [500, 2000], reference: free}
  delta_u: {weight: 1}
horizon: 5
parameters:      # <-- here
  psi_dot: [-2, 2]
  psi: [-pi, pi]
  u_prev: [-1, 1]
  psi_dot_ref: [-2, 2]
