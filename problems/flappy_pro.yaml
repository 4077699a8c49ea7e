# empc's own Flappy Bird player: a 48-frame look-ahead that never flaps
# without need, solved exactly on the integer lattice of the game's states.
#
# Everything in the game is an integer: the bird's position and velocity,
# the pipes' positions (−4 px per frame) and gaps. The law works in the
# coordinates of the pipe ahead, given from θ by `initial_state`:
#
#   e  = p − p_ref          the bird's centre below the centre of the gap ahead [px]
#   v  = v                  vertical velocity [px/frame], positive is a descent
#   d  = dx                 px from the bird's left edge to that pipe's right edge
#   dr = p_ref_next − p_ref how much lower the gap after it is [px]
#
# One prediction step is one frame. The bird (see
# ../shared/reference/flappy-game-facts.md; the game updates v first and then
# moves by the NEW velocity, and gravity stops at v = 10):
#   fall  (u = 0, v ≤ 9):  v⁺ = v + 1,  e⁺ = e + v + 1
#   glide (u = 0, v ≥ 9):  v⁺ = 10,     e⁺ = e + 10      (the velocity clip)
#   flap  (u = 1):         v⁺ = −9,     e⁺ = e − 9
# and the pipes move: d⁺ = d − 4, dr⁺ = dr. The model is exact to the pixel.
#
# Where the bird may be depends on where the pipes are (d), so each of the
# three motions comes in five phases of d, and the phases' domains are the
# constraints (`domains: partial`: outside every domain a state is not
# allowed). The bird's 34×24 box meets a pipe's 52 columns while 1 ≤ d ≤ 85,
# and then must lie in its 100-px gap: |e| ≤ 38. The next pipe comes 144 or
# 152 px later (the game alternates; θ does not say which), so its gap binds
# the union of both windows, −151 ≤ d ≤ −59: |e − dr| ≤ 38. Between pipes the
# bird must stay above the ground (crash at p ≥ 392), and gap centres are at
# most 271: so at most 120 px below the gap ahead before it (e ≤ 120) and
# below the next gap after it (e − dr ≤ 120). The second bound is also the
# first one after the pipe is passed and the next one becomes the pipe
# ahead, so a plan that keeps the bounds before the switch still keeps them
# after it. Above the screen a flap is ignored; the lazy player never goes
# there, and e ≥ −180 bounds the lattice.
#
# Cost: |u_0| alone, so the law is the *lazy viable* player: flap only when
# not flapping now would leave no way to keep every gap and the ground for
# the next 48 frames (about one pipe spacing; a shorter look-ahead cannot
# survive the largest changes of gap). Where neither choice can, the problem
# is infeasible and the law is NaN. 3^48 mode sequences are out of reach for
# enumeration; backend `reach` solves it by dynamic programming on the
# lattice in seconds.

name: flappy_pro
description: "Flappy Bird player: exact integer PWA bird and pipes, 48-frame viability look-ahead, flap only when needed"
backend: reach

model:
  sampling_time: "1/30"           # one frame [s]
  states:
    - {name: e, type: integer, unit: px}
    - {name: v, type: integer, unit: px/frame}
    - {name: d, type: integer, unit: px}
    - {name: dr, type: integer, unit: px}
  inputs:
    - {name: u, type: binary}     # 1 = flap
  domains: partial
  modes:
    # -- approach: the pipe ahead is still ahead (d ≥ 86): above the ground, e ≤ 120
    - name: fall_approach
      A: [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [1, 1, -4, 0]
      domain:
        states: {min: [-inf, -inf, 86, -inf], max: [120, 9, inf, inf]}
        inputs: {max: 0.5}
    - name: glide_approach
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [10, 10, -4, 0]
      domain:
        states: {min: [-inf, 9, 86, -inf], max: [120, inf, inf, inf]}
        inputs: {max: 0.5}
    - name: flap_approach
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [-9, -9, -4, 0]
      domain:
        states: {min: [-inf, -inf, 86, -inf], max: [120, inf, inf, inf]}
        inputs: {min: 0.5}
    # -- pipe: inside the pipe ahead (1 ≤ d ≤ 85): the bird's box stays in its gap, |e| ≤ 38
    - name: fall_pipe
      A: [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [1, 1, -4, 0]
      domain:
        states: {min: [-38, -inf, 1, -inf], max: [38, 9, 85, inf]}
        inputs: {max: 0.5}
    - name: glide_pipe
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [10, 10, -4, 0]
      domain:
        states: {min: [-38, 9, 1, -inf], max: [38, inf, 85, inf]}
        inputs: {max: 0.5}
    - name: flap_pipe
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [-9, -9, -4, 0]
      domain:
        states: {min: [-38, -inf, 1, -inf], max: [38, inf, 85, inf]}
        inputs: {min: 0.5}
    # -- between: past it (−58 ≤ d ≤ 0): at most 120 px below the next gap, e − dr ≤ 120
    - name: fall_between
      A: [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [1, 1, -4, 0]
      domain:
        states: {min: [-inf, -inf, -58, -inf], max: [inf, 9, 0, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]
    - name: glide_between
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [10, 10, -4, 0]
      domain:
        states: {min: [-inf, 9, -58, -inf], max: [inf, inf, 0, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]
    - name: flap_between
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [-9, -9, -4, 0]
      domain:
        states: {min: [-inf, -inf, -58, -inf], max: [inf, inf, 0, inf]}
        inputs: {min: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]
    # -- next: inside the next pipe (−151 ≤ d ≤ −59, both spacings): |e − dr| ≤ 38
    - name: fall_next
      A: [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [1, 1, -4, 0]
      domain:
        states: {min: [-inf, -inf, -151, -inf], max: [inf, 9, -59, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 38}, {states: [[-1, 0, 0, 1]], rhs: 38}]
    - name: glide_next
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [10, 10, -4, 0]
      domain:
        states: {min: [-inf, 9, -151, -inf], max: [inf, inf, -59, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 38}, {states: [[-1, 0, 0, 1]], rhs: 38}]
    - name: flap_next
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [-9, -9, -4, 0]
      domain:
        states: {min: [-inf, -inf, -151, -inf], max: [inf, inf, -59, inf]}
        inputs: {min: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 38}, {states: [[-1, 0, 0, 1]], rhs: 38}]
    # -- beyond: past the next pipe (d ≤ −152): e − dr ≤ 120
    - name: fall_beyond
      A: [[1, 1, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [1, 1, -4, 0]
      domain:
        states: {max: [inf, 9, -152, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]
    - name: glide_beyond
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [10, 10, -4, 0]
      domain:
        states: {min: [-inf, 9, -inf, -inf], max: [inf, inf, -152, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]
    - name: flap_beyond
      A: [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
      B: [[0], [0], [0], [0]]
      f: [-9, -9, -4, 0]
      domain:
        states: {max: [inf, inf, -152, inf]}
        inputs: {min: 0.5}
        polytopes: [{states: [[1, 0, 0, -1]], rhs: 120}]

constraints:
  states:                         # lattice bounds for every step 1..N
    min: [-180, -9, -200, -141]
    max: [261, 10, 200, 141]

objective:
  norm: 1
  inputs:
    weight: 1                     # |u_0|: flap only when needed
    steps: [0, 0]
  terminal: none

horizon: 48

# θ, in this order (names from the flappy scenario's vocabulary). p is the
# bird's centre (screen px, y down): its top edge y is in [−47, 379] while a
# flap works and the bird is above the ground; gap centres are 130..271; the
# pipe ahead has 1 ≤ dx ≤ 152 once the first two pipes are passed (the
# scenario clips θ to this box, so at the start the first pipe seems nearer).
parameters:
  p:          {min: -35, max: 391, type: integer}   # px
  v:          {min: -9, max: 10, type: integer}     # px/frame
  p_ref:      {min: 130, max: 271, type: integer}   # px
  p_ref_next: {min: 130, max: 271, type: integer}   # px
  dx:         {min: 1, max: 155, type: integer}     # px

initial_state:
  e: p - p_ref
  v: v
  d: dx
  dr: p_ref_next - p_ref
