# expect: constraints.states.max: expected 2 entries, got 3
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
constraints:
  states:
    min: [-5, -5]
    max: [5, 5, 5]   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
