# The social robot's arm motions (paper 004 section 5 describes body actions "at a high level"; these are ours).
# Each motion: waypoints of the two hands [left, right] in the robot frame (m, x forward, y left, z up; 'rest' is
# the idle posture's hand), each reached along a minimum-jerk curve and held for `seconds`; `oscillate` adds a sine
# to one hand's coordinate (faded in and out). A motion ends at rest, where the idle sway takes over.
# A reaction table may add or replace motions in its own `motions:` section (docs/social.md).
motions:
  open_arms:                       # "be confident": both arms open wide, held, back
    - {hands: [[0.35, 0.42, 1.12], [0.35, -0.42, 1.12]], seconds: 2.0}
    - {hands: rest, seconds: 1.5}
  wave:                            # "succeed": the right hand up beside the head, three side-to-side waves, down
    - {hands: [rest, [0.2, -0.38, 1.42]], seconds: 1.2}
    - {hands: [rest, [0.2, -0.38, 1.42]], seconds: 1.5, oscillate: {hand: right, axis: y, amplitude_m: 0.06, hz: 2.0}}
    - {hands: rest, seconds: 1.5}
  point:                           # the right hand points forward and a little to the right, held
    - {hands: [rest, [0.55, -0.25, 1.2]], seconds: 1.5}
    - {hands: rest, seconds: 1.2}
  present:                         # both hands forward, low, as if offering something
    - {hands: [[0.45, 0.18, 1.0], [0.45, -0.18, 1.0]], seconds: 1.8}
    - {hands: rest, seconds: 1.2}
