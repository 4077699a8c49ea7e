# expect: objective.states.weight: not positive semidefinite (eigenvalue -3)
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states:
    weight: [[1, 0], [0, -3]]   # <-- here
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
