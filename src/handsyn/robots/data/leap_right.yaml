# LEAP hand right, 16 joints (4 fingers x 4).
# Joints = the MJCF's position actuators (limits = their ctrlrange). The MJCF is NOT shipped with handsyn:
# it comes from mujoco_menagerie (leap_hand/right_hand.xml; MIT (LEAP hand authors), see the LICENSE beside the MJCF); point handsyn at it with --mjcf or $HANDSYN_ROBOT_MODELS.
name: leap_right
description: LEAP hand right, 16 joints (4 fingers x 4)
handedness: right
mjcf: {search: leap_hand/right_hand.xml}
joints:
  - {name: if_mcp_act, lower: -0.3140, upper: 2.2300, velocity: 4.0}
  - {name: if_rot_act, lower: -1.0470, upper: 1.0470, velocity: 4.0}
  - {name: if_pip_act, lower: -0.5060, upper: 1.8850, velocity: 4.0}
  - {name: if_dip_act, lower: -0.3660, upper: 2.0420, velocity: 4.0}
  - {name: mf_mcp_act, lower: -0.3140, upper: 2.2300, velocity: 4.0}
  - {name: mf_rot_act, lower: -1.0470, upper: 1.0470, velocity: 4.0}
  - {name: mf_pip_act, lower: -0.5060, upper: 1.8850, velocity: 4.0}
  - {name: mf_dip_act, lower: -0.3660, upper: 2.0420, velocity: 4.0}
  - {name: rf_mcp_act, lower: -0.3140, upper: 2.2300, velocity: 4.0}
  - {name: rf_rot_act, lower: -1.0470, upper: 1.0470, velocity: 4.0}
  - {name: rf_pip_act, lower: -0.5060, upper: 1.8850, velocity: 4.0}
  - {name: rf_dip_act, lower: -0.3660, upper: 2.0420, velocity: 4.0}
  - {name: th_cmc_act, lower: -0.3490, upper: 2.0940, velocity: 4.0}
  - {name: th_axl_act, lower: -0.3490, upper: 2.0940, velocity: 4.0}
  - {name: th_mcp_act, lower: -0.4700, upper: 2.4430, velocity: 4.0}
  - {name: th_ipl_act, lower: -1.3400, upper: 1.8800, velocity: 4.0}
neutral: {"*": 0.0}    # open flat hand
reference: {"*": 0.0}
safe: {"*": 0.0}     # open hand: releases whatever it holds
# the default mapping (handsyn run / demo without --mapping): Eq. 8 robot synergies (robots.mapping.SynergyMapping).
# On the calibration hands of tests/fixtures/robots/labelled_hands.csv (human_hand_video.mp4) it and the direction mapping put
# the digits straight / curled as the person's equally often (99 %); the direction mapping drives LEAP's fist into
# its own palm (9.1 % of simulated (frame, joint) values held off by the robot's body on that video, synergy 4.9 %:
# scripts/sim_tracking.py), so synergy (docs/results/mimicry)
mapping: synergy
joint_map:
  # target = reference + gain * (human - human_reference_deg): 1 deg of human joint -> 1 deg of robot joint
  human_reference_deg: 0.0
  gain: 0.017453
  smoothing: 3
  joints:
    if_mcp_act: {index_mcp: 1.0}
    if_pip_act: {index_pip: 1.0}
    if_dip_act: {index_dip: 1.0}
    mf_mcp_act: {middle_mcp: 1.0}
    mf_pip_act: {middle_pip: 1.0}
    mf_dip_act: {middle_dip: 1.0}
    rf_mcp_act: {ring_mcp: 1.0}
    rf_pip_act: {ring_pip: 1.0}
    rf_dip_act: {ring_dip: 1.0}
    if_rot_act: {sources: {abd_index_middle: 1.0}, human_reference_deg: 12.0, gain: -0.017453}   # spread about a relaxed 12 deg
    rf_rot_act: {sources: {abd_middle_ring: 1.0}, human_reference_deg: 12.0, gain: 0.017453}   # spread about a relaxed 12 deg
    # thumb: a 1:1 joint copy left the LEAP thumb pointing across the palm. Affine map calibrated for mimicry
    # (fingertip direction in the palm frame) on human_hand_video.mp4 by scripts/calibrate_mimicry.py
    # (held out: samples_gesture_test_video.mp4)
    th_cmc_act: {sources: {thumb_cmc: 2.980, thumb_mcp: 2.917, thumb_ip: -2.157, abd_thumb_index: -1.348}, human_reference_deg: 85.1, gain: 0.017453}
    th_axl_act: {sources: {thumb_cmc: -0.802, thumb_mcp: 0.292, thumb_ip: -0.157, abd_thumb_index: -0.211}, human_reference_deg: -20.8, gain: 0.017453}
    th_mcp_act: {sources: {thumb_cmc: 1.306, thumb_mcp: 1.972, thumb_ip: 0.385, abd_thumb_index: -0.274}, human_reference_deg: -28.0, gain: 0.017453}
    th_ipl_act: {sources: {thumb_cmc: -0.553, thumb_mcp: 0.714, thumb_ip: 0.557, abd_thumb_index: -0.448}, human_reference_deg: 12.6, gain: 0.017453}
retarget:
  # fingertip-vector retargeting: robot origin->tip vectors match scaling x human wrist->tip vectors,
  # both expressed in a palm frame built the same way (origin, index, middle and side knuckles).
  # origin in line with the middle finger, like the person's wrist (was [-0.09, 0, 0], 2.9 cm off that line);
  # scaling 1.0 (was 1.15): the better 10th-percentile mimicry on human_hand_video.mp4 (scripts/mimicry.py)
  scaling: 1.0
  origin: {body: palm, offset: [-0.09, -0.0224, -0.0187]}
  frame:
    index: {landmark: 5, body: if_bs}
    middle: {landmark: 9, body: mf_bs}
    side: {landmark: 13, body: rf_bs}
  tips:
    - {landmark: 4, body: th_ds, offset: [0, -0.045, -0.015]}
    - {landmark: 8, body: if_ds, offset: [0, -0.035, 0.015]}
    - {landmark: 12, body: mf_ds, offset: [0, -0.035, 0.015]}
    - {landmark: 16, body: rf_ds, offset: [0, -0.035, 0.015]}
  fixed: []   # command joints held at neutral while retargeting
  regularization: 0.0002    # weight of |q - q_previous|^2 (rad^2) against the summed squared vector error (m^2)
  iterations: 8
mimicry:
  # the mimicry measure (handsyn.robots.mimicry): palm points as the human landmarks 0, 5, 9, 13 (no little
  # finger: the ring knuckle is the side point); digit MCP -> tip
  palm:
    wrist: {body: palm, offset: [-0.09, -0.0224, -0.0187]}   # in line with the middle finger
    index: {body: if_bs}
    middle: {body: mf_bs}
    side: {body: rf_bs, landmark: 13}
  fingers:
    thumb:  {base: {body: th_px}, tip: {body: th_ds, offset: [0, -0.045, -0.015]}}
    index:  {base: {body: if_bs}, tip: {body: if_ds, offset: [0, -0.035, 0.015]}}
    middle: {base: {body: mf_bs}, tip: {body: mf_ds, offset: [0, -0.035, 0.015]}}
    ring:   {base: {body: rf_bs}, tip: {body: rf_ds, offset: [0, -0.035, 0.015]}}
sim:
  # physics of the simulated robot, applied to the loaded Menagerie model (handsyn.sim.physics; docs/robots.md).
  # The fingers' weight is carried, as LEAP's Dynamixel position control does (without it the MCPs hung 0.024 rad
  # below a held command). Gains stay Menagerie's (kp 3): a fist whose fingertips go into the palm is a command
  # into the robot's own body, reported as such (tracking "into own body"), not pushed through.
  gravity_compensation: true
