# expect: objective: required
model:     # <-- here
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
