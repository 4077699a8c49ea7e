# expect: objective.outptus: unknown key; did you mean 'outputs'?
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  outptus:        # <-- here
    weight: [[500, 0], [0, 2000]]
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
