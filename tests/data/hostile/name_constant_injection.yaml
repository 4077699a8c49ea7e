# expect: invalid name
name: hostile
description: "a one-state plant"
constants: {"__import__('os')": 1}   # <-- here
model:
  sampling_time: 0.1
  A: [[1]]
  B: [[1]]
  C: [[1]]
  states: [{name: x, unit: m}]
  inputs: [u]
  outputs: [y]
constraints:
  states: {min: -5, max: 5}
  inputs: {min: -1, max: 1, steps: [0, 1]}
  polytopes:
    - {states: [[1]], inputs: [[1]], rhs: [6]}
objective:
  states: {weight: 1, reference: 0}
  inputs: {weight: 1}
  terminal: {weight: 1}
horizon: 2
parameters:
  x: [-5, 5]
