# expect: constraints.states.mx: unknown key; did you mean 'max'?
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
constraints:
  states:
    min: -5
    mx: 5      # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
