# The social robot's face (paper 004 section 5: jaw, lips and brows driven by the viseme track and the reaction's
# expression): handsyn.social.face drives it; handsyn's own MJCF (face.xml). Slides in metres, hinges in radians.
# Velocity limits: the paper's fastest mouth change is 0.1 s per viseme; the jaw's full opening (0.4 rad) in 0.05 s.
name: face
description: The social robot's face (jaw, lips, mouth corners, brows, head nod / shake) for lip-sync
mjcf: {package: face.xml}
joints:
  - {name: jaw,          lower: -0.02,  upper: 0.4,   velocity: 8.0}
  - {name: upper_lip,    lower: -0.004, upper: 0.008, velocity: 0.25}
  - {name: lower_lip,    lower: -0.004, upper: 0.01,  velocity: 0.25}
  - {name: lips_forward, lower: 0.0,    upper: 0.01,  velocity: 0.25}
  - {name: corner_l_out, lower: -0.012, upper: 0.008, velocity: 0.25}
  - {name: corner_r_out, lower: -0.012, upper: 0.008, velocity: 0.25}
  - {name: corner_l_up,  lower: -0.008, upper: 0.008, velocity: 0.25}
  - {name: corner_r_up,  lower: -0.008, upper: 0.008, velocity: 0.25}
  - {name: brow_l_lift,  lower: -0.004, upper: 0.008, velocity: 0.1}
  - {name: brow_r_lift,  lower: -0.004, upper: 0.008, velocity: 0.1}
  - {name: brow_l_tilt,  lower: -0.4,   upper: 0.4,   velocity: 4.0}
  - {name: brow_r_tilt,  lower: -0.4,   upper: 0.4,   velocity: 4.0}
  - {name: head_pitch,   lower: -0.35,  upper: 0.35,  velocity: 3.0}
  - {name: head_yaw,     lower: -0.5,   upper: 0.5,   velocity: 3.0}
neutral: {"*": 0.0}
reference: {"*": 0.0}
safe: {"*": 0.0}
view: {azimuth: 90, elevation: -5, distance: 0.3, lookat: [0, -0.05, 0]}
