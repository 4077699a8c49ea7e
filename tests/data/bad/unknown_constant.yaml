# expect: model.B[0][0]: expected a number, got 'K1*Tss' (unknown name 'Tss'; did you mean 'Ts'?)
constants: {K1: 92.88, Ts: 0.02}
model:
  A: [[1]]
  B: [["K1*Tss"]]   # <-- here
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 5
parameters: {x1: [-1, 1]}
