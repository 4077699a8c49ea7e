# expect: model.sampling_tme: unknown key; did you mean 'sampling_time'?
model:
  sampling_tme: 0.1   # <-- here
  A: [[1, 1], [0, 1]]
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
