# expect: parameters.psi_rf: unknown parameter; did you mean 'psi_ref'?
model:
  A: [[1, 0.02], [0, 1]]
  B: [[0], [0.1]]
  states: [psi, psi_dot]
objective:
  states: {weight: 1, reference: free}
  inputs: {weight: 1}
horizon: 5
parameters:
  psi: [-3, 3]
  psi_dot: [-2, 2]
  psi_rf: [-3, 3]      # <-- here
  psi_dot_ref: [-2, 2]
