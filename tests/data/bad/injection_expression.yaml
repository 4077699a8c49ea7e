# expect: model.A[0][0]: expected a number, got "__import__('os').system('echo pwned')" (function calls not allowed
model:
  A: [["__import__('os').system('echo pwned')", 1], [0, 1]]   # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
