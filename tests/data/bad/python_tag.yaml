# expect: model.A: unsupported YAML tag 'tag:yaml.org,2002:python/object/apply:os.system'
model:
  A: !!python/object/apply:os.system ["echo pwned"]   # <-- here
  B: [[0.5], [1]]
objective:
  states: {weight: 1}
  inputs: {weight: 1}
horizon: 10
parameters: {x1: [-5, 5], x2: [-5, 5]}
