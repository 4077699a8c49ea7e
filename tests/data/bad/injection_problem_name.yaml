# expect: name: invalid name 'drone; rm -rf /'
name: "drone; rm -rf /"   # <-- here
model:
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
