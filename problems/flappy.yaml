# Flappy Bird player (the paper's first example): hybrid explicit MPC.
#
# The game runs at 30 frames per second and the controller is called once per
# frame; one prediction step is one frame. The bird moves only vertically:
#
#   x = [p, v]   p: vertical position of the bird's top edge [px], y grows DOWN
#                v: vertical velocity [px/frame], positive v is a DESCENT
#   u ∈ {0, 1}   flap (1) or not (0) — a binary input
#
# Two modes (a piecewise-affine model, x⁺ = A_i x + B_i u + f_i):
#   noflap (u = 0):  p⁺ = p + v,  v⁺ = v + 1      (free fall, gravity g = 1)
#   flap   (u = 1):  p⁺ = p − 9,  v⁺ = −9         (a flap resets v to −h, h = 9)
# The domains are written on the input, as in the paper: u ≤ 0.5 and
# u ≥ 0.5. Since u is binary the two half-lines meet only at u = 0.5, which
# u never takes, so exactly one mode applies at u = 0 and at u = 1.
#
# Cost: Σ_{k=0}^{N-1} |p_k − p_ref|   (norm 1 on the output y = p = C x),
# with p_ref free — the centre of the gap of the next pipe pair, supplied at
# run time. u_{N-1} never enters the cost, so N = 5 looks 4 frames ahead.
# No input penalty and no terminal cost.
#
# θ = (p, v, p_ref): the measured state, then the free output reference.
#
# Known model/game mismatch (see the paper and the game's source): the game
# moves the bird by the NEW velocity (p⁺ = p + v + 1) and clips v at 10; the
# model does neither. The model knows nothing about pipes.

name: flappy
description: "Flappy Bird player: two-mode PWA bird, binary flap input, 1-norm tracking of the gap centre"

model:
  sampling_time: "1/30"           # one frame [s] (informational)
  states:
    - {name: p, unit: px}         # vertical position (down is positive)
    - {name: v, unit: px/frame}   # vertical velocity (positive = falling)
  inputs:
    - {name: u, type: binary}     # 1 = flap; binary implies u ∈ {0, 1}
  outputs:
    - {name: p, unit: px}         # y = p; its free reference is the parameter p_ref
  # `modes` replaces A/B/C/D/f at the model level. Every mode gives its own
  # matrices (all with the same sizes) and its domain: the (x, u) set where
  # it applies, as bounds on states/inputs and/or polytopes Ex x + Eu u ≤ rhs.
  # Domains may touch but not overlap, and must cover the allowed (x, u).
  modes:
    - name: noflap                # u = 0: free fall
      A: [[1, 1],
          [0, 1]]
      B: [[0],
          [0]]
      f: [0, 1]                   # gravity: v⁺ = v + 1
      C: [[1, 0]]                 # y = p
      domain:
        inputs: {max: 0.5}        # u ≤ 0.5, i.e. u = 0
    - name: flap                  # u = 1: jump
      A: [[1, 0],
          [0, 0]]
      B: [[0],
          [0]]
      f: [-9, -9]                 # p⁺ = p − 9, v⁺ = −9
      C: [[1, 0]]
      domain:
        inputs: {min: 0.5}        # u ≥ 0.5, i.e. u = 1

# No constraints: the binary input is bounded by its type, and the model
# has no walls (the ground and pipes are the game's business).

objective:
  norm: 1                         # Σ ‖W (y_k − r)‖_1; weights need not be square or PSD
  outputs:
    weight: 1                     # |p_k − p_ref|
    reference: free               # p_ref joins θ
    steps: [0, N-1]               # k = 0..N-1 (the default, written out)
  terminal: none

horizon: 5

# Parameter box (the explicit law is computed on it; outside it the player
# must clip θ). Game facts (sourabhv/FlappyBirdClone, 288×512 screen, p is
# the bird's top edge, the bird is 24 px tall):
#   p: the game never moves the bird below BASEY − 24 = 404.48 − 24 = 380.48
#      (it crashes once p + 24 ≥ BASEY − 1). There is no ceiling, but a flap
#      is ignored unless p > −48; after the last accepted flap the bird rises
#      9 px, then 8 + 7 + ... + 1 = 36 px more, so p ≥ −48 − 9 − 36 = −93.
#   v: a flap sets v = −9; gravity (+1/frame) stops at v = 10.
#   p_ref: gap top is uniform on 80..221 and the gap is 100 px, so the gap
#      centre is on 130..271 (a player that aims with an offset, e.g. the
#      bird's centre p + 12 at the gap centre, must widen this box).
parameters:
  p:     [-93, 381]               # px, every position the game can produce
  v:     [-9, 10]                 # px/frame
  p_ref: [130, 271]               # px, centre of the next pipe gap
