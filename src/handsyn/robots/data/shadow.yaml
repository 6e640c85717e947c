# Shadow Dexterous Hand E3M5 right, 20 actuators (24 joints, distal pairs coupled).
# Joints = the MJCF's position actuators (limits = their ctrlrange). The MJCF is NOT shipped with handsyn:
# it comes from mujoco_menagerie (shadow_hand/right_hand.xml; Apache-2.0 (Shadow Robot Company), see the LICENSE beside the MJCF); point handsyn at it with --mjcf or $HANDSYN_ROBOT_MODELS.
name: shadow
description: Shadow Dexterous Hand E3M5 right, 20 actuators (24 joints, distal pairs coupled)
handedness: right
mjcf: {search: shadow_hand/right_hand.xml}
joints:
  - {name: rh_A_WRJ2, lower: -0.5236, upper: 0.1745, velocity: 2.0}
  - {name: rh_A_WRJ1, lower: -0.6981, upper: 0.4887, velocity: 2.0}
  - {name: rh_A_THJ5, lower: -1.0472, upper: 1.0472, velocity: 2.0}
  - {name: rh_A_THJ4, lower: 0.0000, upper: 1.2217, velocity: 2.0}
  - {name: rh_A_THJ3, lower: -0.2094, upper: 0.2094, velocity: 2.0}
  - {name: rh_A_THJ2, lower: -0.6981, upper: 0.6981, velocity: 2.0}
  - {name: rh_A_THJ1, lower: -0.2618, upper: 1.5708, velocity: 2.0}
  - {name: rh_A_FFJ4, lower: -0.3491, upper: 0.3491, velocity: 2.0}
  - {name: rh_A_FFJ3, lower: -0.2618, upper: 1.5708, velocity: 2.0}
  - {name: rh_A_FFJ0, lower: 0.0000, upper: 3.1415, velocity: 2.0}
  - {name: rh_A_MFJ4, lower: -0.3491, upper: 0.3491, velocity: 2.0}
  - {name: rh_A_MFJ3, lower: -0.2618, upper: 1.5708, velocity: 2.0}
  - {name: rh_A_MFJ0, lower: 0.0000, upper: 3.1415, velocity: 2.0}
  - {name: rh_A_RFJ4, lower: -0.3491, upper: 0.3491, velocity: 2.0}
  - {name: rh_A_RFJ3, lower: -0.2618, upper: 1.5708, velocity: 2.0}
  - {name: rh_A_RFJ0, lower: 0.0000, upper: 3.1415, velocity: 2.0}
  - {name: rh_A_LFJ5, lower: 0.0000, upper: 0.7854, velocity: 2.0}
  - {name: rh_A_LFJ4, lower: -0.3491, upper: 0.3491, velocity: 2.0}
  - {name: rh_A_LFJ3, lower: -0.2618, upper: 1.5708, velocity: 2.0}
  - {name: rh_A_LFJ0, lower: 0.0000, upper: 3.1415, velocity: 2.0}
neutral: {"*": 0.0}    # open flat hand
reference: {"*": 0.0}
safe: {"*": 0.0}     # open hand: releases whatever it holds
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
    rh_A_FFJ3: {index_mcp: 1.0}
    rh_A_FFJ0: {index_pip: 1.0, index_dip: 1.0}
    rh_A_MFJ3: {middle_mcp: 1.0}
    rh_A_MFJ0: {middle_pip: 1.0, middle_dip: 1.0}
    rh_A_RFJ3: {ring_mcp: 1.0}
    rh_A_RFJ0: {ring_pip: 1.0, ring_dip: 1.0}
    rh_A_LFJ3: {pinky_mcp: 1.0}
    rh_A_LFJ0: {pinky_pip: 1.0, pinky_dip: 1.0}
    rh_A_FFJ4: {sources: {abd_index_middle: 1.0}, human_reference_deg: 12.0, gain: -0.017453}   # spread about a relaxed 12 deg
    rh_A_RFJ4: {sources: {abd_middle_ring: 1.0}, human_reference_deg: 12.0, gain: -0.017453}  # spread about a relaxed 12 deg: -RFJ4 moves the ring away from the middle finger
    # the little finger spreads from the middle finger by both gaps (-LFJ4 moves it away from the ring)
    rh_A_LFJ4: {sources: {abd_middle_ring: 1.0, abd_ring_pinky: 1.0}, human_reference_deg: 24.0, gain: -0.017453}
    rh_A_THJ4: {thumb_cmc: 1.0}
    rh_A_THJ2: {thumb_mcp: 1.0}
    rh_A_THJ1: {thumb_ip: 1.0}
retarget:
  # fingertip-vector retargeting: robot origin->tip vectors match scaling x human wrist->tip vectors,
  # both expressed in a palm frame built the same way (origin, index, middle and side knuckles).
  scaling: 1.0
  origin: {body: rh_palm, offset: [0, 0, 0]}
  frame:
    index: {landmark: 5, body: rh_ffknuckle}
    middle: {landmark: 9, body: rh_mfknuckle}
    side: {landmark: 17, body: rh_lfknuckle}
  tips:
    - {landmark: 4, body: rh_thdistal, offset: [0, 0, 0.03]}
    - {landmark: 8, body: rh_ffdistal, offset: [0, 0, 0.026]}
    - {landmark: 12, body: rh_mfdistal, offset: [0, 0, 0.026]}
    - {landmark: 16, body: rh_rfdistal, offset: [0, 0, 0.026]}
    - {landmark: 20, body: rh_lfdistal, offset: [0, 0, 0.026]}
  fixed: [rh_A_WRJ2, rh_A_WRJ1]   # command joints held at neutral while retargeting
  regularization: 0.0002    # weight of |q - q_previous|^2 (rad^2) against the summed squared vector error (m^2)
  iterations: 8
mimicry:
  # the mimicry measure (handsyn.robots.mimicry): palm points as the human landmarks 0, 5, 9, 17; digit MCP -> tip
  palm:
    wrist: {body: rh_palm}
    index: {body: rh_ffknuckle}
    middle: {body: rh_mfknuckle}
    side: {body: rh_lfknuckle, landmark: 17}
  fingers:
    thumb:  {base: {body: rh_thmiddle}, tip: {body: rh_thdistal, offset: [0, 0, 0.03]}}
    index:  {base: {body: rh_ffproximal}, tip: {body: rh_ffdistal, offset: [0, 0, 0.026]}}
    middle: {base: {body: rh_mfproximal}, tip: {body: rh_mfdistal, offset: [0, 0, 0.026]}}
    ring:   {base: {body: rh_rfproximal}, tip: {body: rh_rfdistal, offset: [0, 0, 0.026]}}
    pinky:  {base: {body: rh_lfproximal}, tip: {body: rh_lfdistal, offset: [0, 0, 0.026]}}
sim:
  # physics of the simulated robot, applied to the loaded Menagerie model (handsyn.sim.physics; docs/robots.md).
  # Menagerie's finger actuators (kp 0.4-1 N m/rad, +-1 N m) sag 0.06 rad under the hand's weight (wrist) and lag
  # the command; the weight is carried and the finger loops are stiffer (the wrists keep their gains).
  gravity_compensation: true
  actuators:
    "*": {kp: 3.0, forcerange: [-3.0, 3.0]}
    rh_A_WRJ2: {kp: 10.0, forcerange: [-10.0, 10.0]}
    rh_A_WRJ1: {kp: 8.0, forcerange: [-5.0, 5.0]}
  # the proximal phalanx's collision box meets the palm's (and the little finger's, its metacarpal's) at 90 deg
  # of MCP flexion, which the real hand reaches: spurious contacts two links apart, not a finger in the way
  exclude_contacts:
    - [rh_palm, rh_ffproximal]
    - [rh_palm, rh_mfproximal]
    - [rh_palm, rh_rfproximal]
    - [rh_lfmetacarpal, rh_lfproximal]
