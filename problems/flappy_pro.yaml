# empc's own Flappy Bird player (first step): the paper's formulation with the
# game's exact dynamics. Same game, same controller rate (one call per frame,
# one prediction step per frame) as problems/flappy.yaml; what changes:
#
#   x = [p, v]   p: vertical CENTRE of the bird's 34×24 box [px], y grows DOWN
#                v: vertical velocity [px/frame], positive v is a DESCENT
#   u ∈ {0, 1}   flap (1) or not (0)
#
# The game updates v first and then moves the bird by the NEW velocity, and
# gravity stops at v = 10 (see ../shared/reference/flappy-game-facts.md):
#   fall  (u = 0, v ≤ 9):  v⁺ = v + 1,  p⁺ = p + v + 1
#   glide (u = 0, v ≥ 9):  v⁺ = 10,     p⁺ = p + 10     (the velocity clip)
#   flap  (u = 1):         v⁺ = −9,     p⁺ = p − 9
# At v = 9 fall and glide agree (v⁺ = 10, p⁺ = p + 10), so their domains
# touch there without overlapping. The model is exact: for every reachable
# (p, v) it predicts the game's next frame to the pixel.
#
# Cost: Σ_{k=0}^{N-1} |p_k − p_ref| with p_ref the gap centre of the target
# pipe, as in the paper. θ = (p, v, p_ref), names from the scenario's
# vocabulary (p, v, p_ref, p_ref_next, dx, gap_top).

name: flappy_pro
description: "Flappy Bird player: exact three-mode PWA bird (fall, velocity clip, flap), 1-norm tracking of the gap centre"

model:
  sampling_time: "1/30"           # one frame [s]
  states:
    - {name: p, unit: px}         # centre of the bird (down is positive)
    - {name: v, unit: px/frame}
  inputs:
    - {name: u, type: binary}     # 1 = flap
  outputs:
    - {name: p, unit: px}
  modes:
    - name: fall                  # gravity, then move by the new velocity
      A: [[1, 1],
          [0, 1]]
      B: [[0], [0]]
      f: [1, 1]                   # p⁺ = p + v + 1, v⁺ = v + 1
      C: [[1, 0]]
      domain:
        states: {max: [inf, 9]}   # v ≤ 9
        inputs: {max: 0.5}        # u = 0
    - name: glide                 # at the clip: v stays 10
      A: [[1, 0],
          [0, 0]]
      B: [[0], [0]]
      f: [10, 10]                 # p⁺ = p + 10, v⁺ = 10
      C: [[1, 0]]
      domain:
        states: {min: [-inf, 9]}  # v ≥ 9
        inputs: {max: 0.5}
    - name: flap
      A: [[1, 0],
          [0, 0]]
      B: [[0], [0]]
      f: [-9, -9]                 # p⁺ = p − 9, v⁺ = −9
      C: [[1, 0]]
      domain:
        inputs: {min: 0.5}        # u = 1

objective:
  norm: 1
  outputs:
    weight: 1                     # |p_k − p_ref|
    reference: free               # p_ref joins θ
    steps: [0, N-1]
  terminal: none

horizon: 5

# Parameter box: the bird's top edge y is in [−93, 381] (see flappy.yaml), so
# its centre p = y + 12 is in [−81, 393]; v in [−9, 10]; gap centres 130..271.
parameters:
  p:     [-81, 393]               # px
  v:     [-9, 10]                 # px/frame
  p_ref: [130, 271]               # px
