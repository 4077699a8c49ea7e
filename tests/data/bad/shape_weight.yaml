# expect: objective.outputs.weight: expected 2×2, got 3×3
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  outputs:
    weight: [[500, 0, 0], [0, 2000, 0], [0, 0, 1]]   # <-- here
    reference: free
  inputs: {weight: 1}
horizon: 5
parameters: {x1: [-5, 5], x2: [-5, 5], x1_ref: [-1, 1], x2_ref: [-1, 1]}
