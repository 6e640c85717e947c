# The left Mitra hand: mitra.yaml for mitra_left.xml (mitra.xml mirrored); the same joints, limits and mappings.
# Mitra-like humanoid hand (Olikkal et al. 2024, sections 2.2 and 6): one servo per digit drives the MCP through a
# cable; the PIP and DIP follow the MCP. Command = MCP flexion of each digit, rad (0 = straight).
name: mitra_left
description: Mitra-like 5-DoF humanoid hand (left, mitra mirrored), one flexion DoF per digit (PIP/DIP coupled to the MCP)
handedness: left
mjcf: {package: mitra_left.xml}
joints:
  - {name: thumb,  actuator: thumb,  lower: 0.0, upper: 1.2,  velocity: 5.0}   # hobby servo, ~0.1 s / 60 deg
  - {name: index,  actuator: index,  lower: 0.0, upper: 1.57, velocity: 5.0}
  - {name: middle, actuator: middle, lower: 0.0, upper: 1.57, velocity: 5.0}
  - {name: ring,   actuator: ring,   lower: 0.0, upper: 1.57, velocity: 5.0}
  - {name: pinky,  actuator: pinky,  lower: 0.0, upper: 1.57, velocity: 5.0}
neutral: {"*": "0%"}        # open palm
reference: {"*": "50%"}     # the paper's 50 % flexed reference: above = flexion, below = extension
safe: {"*": "0%"}           # open hand: nothing gripped, nothing pinched
coupling:                   # passive joints (MJCF joint equality constraints), joint = ratio * MCP
  - {joint: thumb_ip,   follows: thumb,  ratio: 1.0}
  - {joint: index_pip,  follows: index,  ratio: 1.0}
  - {joint: index_dip,  follows: index,  ratio: 0.7}
  - {joint: middle_pip, follows: middle, ratio: 1.0}
  - {joint: middle_dip, follows: middle, ratio: 0.7}
  - {joint: ring_pip,   follows: ring,   ratio: 1.0}
  - {joint: ring_dip,   follows: ring,   ratio: 0.7}
  - {joint: pinky_pip,  follows: pinky,  ratio: 1.0}
  - {joint: pinky_dip,  follows: pinky,  ratio: 0.7}
# the default mapping (handsyn run / demo without --mapping): each fingertip's direction in the palm frame, near
# the joint mapping's command (robots.mapping.DirectionRetargeting), chosen on the held-out gesture_test_video
# (docs/results/mimicry)
mapping: direction
joint_map:
  # target = reference + gain * (human - human_reference_deg); gain defaults to (upper - lower) / human_range_deg,
  # so a human digit at 45 deg mean flexion gives the 50 % reference and 90 deg gives the upper limit.
  human_reference_deg: 45.0
  human_range_deg: 90.0
  smoothing: 3              # moving-average window, frames (the paper's moving average)
  joints:
    thumb:  {thumb_mcp: 0.5, thumb_ip: 0.5}
    index:  {index_mcp: 0.5, index_pip: 0.5}
    middle: {middle_mcp: 0.5, middle_pip: 0.5}
    ring:   {ring_mcp: 0.5, ring_pip: 0.5}
    pinky:  {pinky_mcp: 0.5, pinky_pip: 0.5}
mimicry:
  # the mimicry measure (handsyn.robots.mimicry): palm points as the human landmarks 0, 5, 9, 17; digit MCP -> tip
  palm:
    wrist: {body: palm}
    index: {body: index_base}
    middle: {body: middle_base}
    side: {body: pinky_base, landmark: 17}
  fingers:
    thumb:  {base: {body: thumb_proximal}, tip: {body: thumb_distal, offset: [0, 0, 0.028]}}
    index:  {base: {body: index_base}, tip: {body: index_distal, offset: [0, 0, 0.022]}}
    middle: {base: {body: middle_base}, tip: {body: middle_distal, offset: [0, 0, 0.024]}}
    ring:   {base: {body: ring_base}, tip: {body: ring_distal, offset: [0, 0, 0.022]}}
    pinky:  {base: {body: pinky_base}, tip: {body: pinky_distal, offset: [0, 0, 0.02]}}
sim:
  # physics of the simulated robot (handsyn.sim.physics; docs/robots.md): the fingers' weight is carried, as the
  # real hand's position controller does (without it they hung 0.003-0.005 rad below a held command), and the
  # position loop is stiffer: mitra.xml's kp 1.5 N m/rad lagged a moving command by up to 0.13 rad (p95 on
  # human_hand_video; 0.011 at kp 5; kp 10 overshoots with the model's kv 0.04)
  gravity_compensation: true
  actuators:
    "*": {kp: 5.0}
