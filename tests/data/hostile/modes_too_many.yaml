# expect: model.modes: at most 64 modes, got 65
name: hostile_pwa
model:
  states: [p, v]
  inputs: [{name: u, type: binary}]
  outputs: [p]
  modes:   # <-- here
    - {name: m0, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [0, -10], max: [1, 10]}}}
    - {name: m1, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [1, -10], max: [2, 10]}}}
    - {name: m2, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [2, -10], max: [3, 10]}}}
    - {name: m3, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [3, -10], max: [4, 10]}}}
    - {name: m4, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [4, -10], max: [5, 10]}}}
    - {name: m5, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [5, -10], max: [6, 10]}}}
    - {name: m6, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [6, -10], max: [7, 10]}}}
    - {name: m7, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [7, -10], max: [8, 10]}}}
    - {name: m8, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [8, -10], max: [9, 10]}}}
    - {name: m9, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [9, -10], max: [10, 10]}}}
    - {name: m10, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [10, -10], max: [11, 10]}}}
    - {name: m11, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [11, -10], max: [12, 10]}}}
    - {name: m12, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [12, -10], max: [13, 10]}}}
    - {name: m13, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [13, -10], max: [14, 10]}}}
    - {name: m14, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [14, -10], max: [15, 10]}}}
    - {name: m15, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [15, -10], max: [16, 10]}}}
    - {name: m16, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [16, -10], max: [17, 10]}}}
    - {name: m17, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [17, -10], max: [18, 10]}}}
    - {name: m18, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [18, -10], max: [19, 10]}}}
    - {name: m19, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [19, -10], max: [20, 10]}}}
    - {name: m20, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [20, -10], max: [21, 10]}}}
    - {name: m21, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [21, -10], max: [22, 10]}}}
    - {name: m22, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [22, -10], max: [23, 10]}}}
    - {name: m23, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [23, -10], max: [24, 10]}}}
    - {name: m24, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [24, -10], max: [25, 10]}}}
    - {name: m25, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [25, -10], max: [26, 10]}}}
    - {name: m26, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [26, -10], max: [27, 10]}}}
    - {name: m27, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [27, -10], max: [28, 10]}}}
    - {name: m28, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [28, -10], max: [29, 10]}}}
    - {name: m29, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [29, -10], max: [30, 10]}}}
    - {name: m30, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [30, -10], max: [31, 10]}}}
    - {name: m31, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [31, -10], max: [32, 10]}}}
    - {name: m32, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [32, -10], max: [33, 10]}}}
    - {name: m33, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [33, -10], max: [34, 10]}}}
    - {name: m34, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [34, -10], max: [35, 10]}}}
    - {name: m35, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [35, -10], max: [36, 10]}}}
    - {name: m36, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [36, -10], max: [37, 10]}}}
    - {name: m37, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [37, -10], max: [38, 10]}}}
    - {name: m38, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [38, -10], max: [39, 10]}}}
    - {name: m39, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [39, -10], max: [40, 10]}}}
    - {name: m40, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [40, -10], max: [41, 10]}}}
    - {name: m41, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [41, -10], max: [42, 10]}}}
    - {name: m42, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [42, -10], max: [43, 10]}}}
    - {name: m43, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [43, -10], max: [44, 10]}}}
    - {name: m44, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [44, -10], max: [45, 10]}}}
    - {name: m45, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [45, -10], max: [46, 10]}}}
    - {name: m46, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [46, -10], max: [47, 10]}}}
    - {name: m47, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [47, -10], max: [48, 10]}}}
    - {name: m48, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [48, -10], max: [49, 10]}}}
    - {name: m49, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [49, -10], max: [50, 10]}}}
    - {name: m50, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [50, -10], max: [51, 10]}}}
    - {name: m51, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [51, -10], max: [52, 10]}}}
    - {name: m52, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [52, -10], max: [53, 10]}}}
    - {name: m53, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [53, -10], max: [54, 10]}}}
    - {name: m54, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [54, -10], max: [55, 10]}}}
    - {name: m55, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [55, -10], max: [56, 10]}}}
    - {name: m56, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [56, -10], max: [57, 10]}}}
    - {name: m57, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [57, -10], max: [58, 10]}}}
    - {name: m58, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [58, -10], max: [59, 10]}}}
    - {name: m59, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [59, -10], max: [60, 10]}}}
    - {name: m60, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [60, -10], max: [61, 10]}}}
    - {name: m61, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [61, -10], max: [62, 10]}}}
    - {name: m62, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [62, -10], max: [63, 10]}}}
    - {name: m63, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [63, -10], max: [64, 10]}}}
    - {name: m64, A: [[1, 0], [0, 1]], B: [[0], [0]], domain: {states: {min: [64, -10], max: [65, 10]}}}
objective:
  norm: 1
  outputs: {weight: 1, reference: free}
horizon: 2
parameters:
  p: [0, 400]
  v: [-9, 10]
  p_ref: [50, 350]
