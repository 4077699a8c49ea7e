# expect: constraints.polytopes[0].rsh: unknown key; did you mean 'rhs'?
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
constraints:
  polytopes:
    - states: [[1, 1]]
      rsh: [3]       # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
