# expect: objective.inputs: required: a positive definite weight on u (the QP needs a strictly convex cost)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:       # <-- here
  states: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
