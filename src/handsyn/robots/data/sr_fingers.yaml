# Two supernumerary robotic fingers worn at the wrist (Wu and Asada, paper 001 section II): robotic thumb RT and
# robotic finger RF, 3 DoF each. They move in concert with the human hand: RT with the thumb, RF with the fingers
# (the in-phase first grasp synergy of paper 001 Fig. 5). Angles rad, 0 = pointing straight out.
name: sr_fingers
description: Two supernumerary robotic fingers (RT, RF), 3 DoF each, worn at the wrist
mjcf: {package: sr_fingers.xml}
joints:
  - {name: rt_j1, lower: -2.618, upper: 2.618, velocity: 5.0}   # AX-12A: 59 rpm no load = 6.2 rad/s
  - {name: rt_j2, lower: -1.745, upper: 1.745, velocity: 5.0}
  - {name: rt_j3, lower: -1.745, upper: 1.745, velocity: 5.0}
  - {name: rf_j1, lower: -2.618, upper: 2.618, velocity: 5.0}
  - {name: rf_j2, lower: -1.745, upper: 1.745, velocity: 5.0}
  - {name: rf_j3, lower: -1.745, upper: 1.745, velocity: 5.0}
neutral: {"*": 0.0}
reference: {"*": 0.0}
safe: {"*": 0.0}             # straight out, away from the wearer's hand
# the default mapping (handsyn run / demo without --mapping): Eq. 8 robot synergies (robots.mapping.SynergyMapping).
# The direction mapping bent RT to point where the person's thumb points (the fingers sit on the wrist, not where a
# thumb grows), so a straight thumb made a half-bent RT; on the calibration hands of tests/fixtures/robots/labelled_hands.csv
# (human_hand_video.mp4) the synergy mapping's digits are straight / curled as the person's in 100 % of cases,
# the direction mapping's in 96 % (docs/results/mimicry)
mapping: synergy
joint_map:
  human_reference_deg: 0.0
  human_range_deg: 180.0     # gain (upper - lower) / 180 deg: 1 rad of robot per ~51 deg of human flexion
  smoothing: 3
  joints:
    # RT follows the thumb's direction (issue 10): affine map calibrated for mimicry on human_hand_video.mp4 by
    # scripts/calibrate_mimicry.py (held out: samples_gesture_test_video.mp4)
    rt_j1: {sources: {thumb_cmc: -0.119, thumb_mcp: -0.103, thumb_ip: 0.128, abd_thumb_index: -0.661}, human_reference_deg: 55.0, gain: 0.017453}
    rt_j2: {sources: {thumb_cmc: 2.055, thumb_mcp: 1.851, thumb_ip: 0.218, abd_thumb_index: -0.304}, human_reference_deg: 22.9, gain: 0.017453}
    rt_j3: {sources: {thumb_cmc: -1.141, thumb_mcp: 2.031, thumb_ip: 1.213, abd_thumb_index: -0.811}, human_reference_deg: 48.1, gain: 0.017453}
    rf_j1: {abd_index_middle: 0.5, abd_middle_ring: 0.5}
    rf_j2: {index_mcp: 0.25, middle_mcp: 0.25, ring_mcp: 0.25, pinky_mcp: 0.25}
    rf_j3: {index_pip: 0.25, middle_pip: 0.25, ring_pip: 0.25, pinky_pip: 0.25}
glove_pairing:
  # the stated rule that pairs a CyberGlove posture with an SR posture where no paired recording exists
  # (handsyn.pls.postures_from_glove; scripts/synergy_control.py, benchmarks/bench_pls.py): robot joint ->
  # {glove DoF: weight}, radians on both sides; RT follows the thumb, RF the mean of the four fingers
  rt_j1: {T_Rot: 1.0, T_ABD: 0.5}
  rt_j2: {T_MCP: 1.0}
  rt_j3: {T_IP: 1.0}
  rf_j1: {I_ABD: 0.25, M_ABD: 0.25, R_ABD: 0.25, L_ABD: 0.25}
  rf_j2: {I_MCP: 0.25, M_MCP: 0.25, R_MCP: 0.25, L_MCP: 0.25}
  rf_j3: {I_PIP: 0.25, M_PIP: 0.25, R_PIP: 0.25, L_PIP: 0.25}
mimicry:
  # the mimicry measure (handsyn.robots.mimicry). The fingers are worn at the wrist, so the "palm" is the mount:
  # straight out (+z) is the fingers' direction, flexion (+j2, +j3) turns towards -y, the side the palm faces.
  # RT follows the person's thumb, RF the mean direction of the four fingers (the in-phase grasp synergy).
  palm:
    wrist: {body: mount}
    index: {body: mount, offset: [0.03, 0, 0.09]}
    middle: {body: mount, offset: [0, 0, 0.092]}
    side: {body: mount, offset: [-0.03, 0, 0.085], landmark: 17}
  fingers:
    rt: {follows: thumb, base: {body: rt_base}, tip: {body: rt_link3, offset: [0, 0, 0.07]}}
    rf: {follows: [index, middle, ring, pinky], base: {body: rf_base}, tip: {body: rf_link3, offset: [0, 0, 0.09]}}
sim:
  # physics of the simulated robot (handsyn.sim.physics; docs/robots.md): the links' weight is carried, as a
  # position controller does (without it they hung up to 0.004 rad below a held command), and the position loop
  # is stiffer: sr_fingers.xml's kp 6 N m/rad lagged a moving command by up to 0.1 rad (p95; 0.005 at kp 15)
  gravity_compensation: true
  actuators:
    "*": {kp: 15.0}
