# expect: YAML syntax error
model:
  A: [[1, 1], [0, 1]
  B: [[0.5], [1]]   # <-- here
horizon: 10
