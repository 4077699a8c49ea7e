# expect: constraints.inputs.steps: must satisfy 0 ≤ first ≤ last ≤ N-1 = 9, got [0, 10]
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
constraints:
  inputs: {min: -1, max: 1, steps: [0, N]}   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
