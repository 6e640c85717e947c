# Wonik Allegro right hand, 16 joints (4 fingers x 4).
# Joints = the MJCF's position actuators (limits = their ctrlrange). The MJCF is NOT shipped with handsyn:
# it comes from mujoco_menagerie (wonik_allegro/right_hand.xml; BSD-style (Wonik Robotics), see the LICENSE beside the MJCF); point handsyn at it with --mjcf or $HANDSYN_ROBOT_MODELS.
name: allegro
description: Wonik Allegro right hand, 16 joints (4 fingers x 4)
handedness: right
mjcf: {search: wonik_allegro/right_hand.xml}
joints:
  - {name: ffa0, lower: -0.4700, upper: 0.4700, velocity: 3.0}
  - {name: ffa1, lower: -0.1960, upper: 1.6100, velocity: 3.0}
  - {name: ffa2, lower: -0.1740, upper: 1.7090, velocity: 3.0}
  - {name: ffa3, lower: -0.2270, upper: 1.6180, velocity: 3.0}
  - {name: mfa0, lower: -0.4700, upper: 0.4700, velocity: 3.0}
  - {name: mfa1, lower: -0.1960, upper: 1.6100, velocity: 3.0}
  - {name: mfa2, lower: -0.1740, upper: 1.7090, velocity: 3.0}
  - {name: mfa3, lower: -0.2270, upper: 1.6180, velocity: 3.0}
  - {name: rfa0, lower: -0.4700, upper: 0.4700, velocity: 3.0}
  - {name: rfa1, lower: -0.1960, upper: 1.6100, velocity: 3.0}
  - {name: rfa2, lower: -0.1740, upper: 1.7090, velocity: 3.0}
  - {name: rfa3, lower: -0.2270, upper: 1.6180, velocity: 3.0}
  - {name: tha0, lower: 0.2630, upper: 1.3960, velocity: 3.0}
  - {name: tha1, lower: -0.1050, upper: 1.1630, velocity: 3.0}
  - {name: tha2, lower: -0.1890, upper: 1.6440, velocity: 3.0}
  - {name: tha3, lower: -0.1620, upper: 1.7190, velocity: 3.0}
neutral: {"*": 0.0, tha0: 0.2630}    # open flat hand
reference: {"*": 0.0, tha0: 0.2630}
safe: {"*": 0.0, tha0: 0.2630}     # open hand: releases whatever it holds
# the default mapping (handsyn run / demo without --mapping): each fingertip's direction in the palm frame, near
# the joint mapping's command (robots.mapping.DirectionRetargeting), chosen on the held-out gesture_test_video
# (docs/results/mimicry)
mapping: direction
joint_map:
  # target = reference + gain * (human - human_reference_deg): 1 deg of human joint -> 1 deg of robot joint
  human_reference_deg: 0.0
  gain: 0.017453
  smoothing: 3
  joints:
    ffa0: {sources: {abd_index_middle: 1.0}, human_reference_deg: 12.0, gain: 0.017453}    # spread about a relaxed 12 deg: +ffj0 moves the bent index away from the middle finger
    ffa1: {index_mcp: 1.0}
    ffa2: {index_pip: 1.0}
    ffa3: {index_dip: 1.0}
    mfa1: {middle_mcp: 1.0}
    mfa2: {middle_pip: 1.0}
    mfa3: {middle_dip: 1.0}
    rfa0: {sources: {abd_middle_ring: 1.0}, human_reference_deg: 12.0, gain: -0.017453}   # spread about a relaxed 12 deg: -rfj0 moves the bent ring away from the middle finger
    rfa1: {ring_mcp: 1.0}
    rfa2: {ring_pip: 1.0}
    rfa3: {ring_dip: 1.0}
    # thumb: the Allegro thumb opposes with tha0 and swings up with tha2, not as a human thumb flexes, so a
    # 1:1 joint copy folded it across the palm. Affine map calibrated for mimicry (fingertip direction in the palm
    # frame) on human_hand_video.mp4 by scripts/calibrate_mimicry.py (held out: samples_gesture_test_video.mp4)
    tha0: {sources: {thumb_cmc: 1.732, thumb_mcp: 1.800, thumb_ip: 0.977, abd_thumb_index: -0.808}, human_reference_deg: 67.9, gain: 0.017453}
    tha1: {sources: {thumb_cmc: 0.822, thumb_mcp: 1.476, thumb_ip: 0.824, abd_thumb_index: -0.349}, human_reference_deg: 43.1, gain: 0.017453}
    tha2: {sources: {thumb_cmc: 0.903, thumb_mcp: 1.125, thumb_ip: 0.248, abd_thumb_index: -0.473}, human_reference_deg: -47.9, gain: 0.017453}
    tha3: {sources: {thumb_cmc: 2.825, thumb_mcp: 0.529, thumb_ip: -1.514, abd_thumb_index: -0.783}, human_reference_deg: 49.4, gain: 0.017453}
retarget:
  # fingertip-vector retargeting: robot origin->tip vectors match scaling x human wrist->tip vectors,
  # both expressed in a palm frame built the same way (origin, index, middle and side knuckles).
  scaling: 1.2
  origin: {body: palm, offset: [0, 0, -0.095]}
  frame:
    index: {landmark: 5, body: ff_base}
    middle: {landmark: 9, body: mf_base}
    side: {landmark: 13, body: rf_base}
  tips:
    - {landmark: 4, body: th_tip, offset: [0, 0, 0.02]}
    - {landmark: 8, body: ff_tip, offset: [0, 0, 0.01]}
    - {landmark: 12, body: mf_tip, offset: [0, 0, 0.01]}
    - {landmark: 16, body: rf_tip, offset: [0, 0, 0.01]}
  fixed: []   # command joints held at neutral while retargeting
  regularization: 0.0002    # weight of |q - q_previous|^2 (rad^2) against the summed squared vector error (m^2)
  iterations: 8
mimicry:
  # the mimicry measure (handsyn.robots.mimicry): palm points as the human landmarks 0, 5, 9, 13 (no little
  # finger: the ring knuckle is the side point); digit MCP -> tip (the thumb from its flexion joint tha2)
  palm:
    wrist: {body: palm, offset: [0, 0, -0.095]}
    index: {body: ff_base}
    middle: {body: mf_base}
    side: {body: rf_base, landmark: 13}
  fingers:
    thumb:  {base: {body: th_medial}, tip: {body: th_tip, offset: [0, 0, 0.02]}}
    index:  {base: {body: ff_proximal}, tip: {body: ff_tip, offset: [0, 0, 0.01]}}
    middle: {base: {body: mf_proximal}, tip: {body: mf_tip, offset: [0, 0, 0.01]}}
    ring:   {base: {body: rf_proximal}, tip: {body: rf_tip, offset: [0, 0, 0.01]}}
sim:
  # physics of the simulated robot, applied to the loaded Menagerie model (handsyn.sim.physics; docs/robots.md).
  # Menagerie's kp 1 N m/rad against damping 0.1 N m s/rad is a 0.1 s lag (0.16 rad median behind the command on
  # human_hand_video) and a 0.03 rad sag under the fingers' weight: a stiffer position loop, weight carried.
  gravity_compensation: true
  actuators:
    "*": {kp: 5.0}
