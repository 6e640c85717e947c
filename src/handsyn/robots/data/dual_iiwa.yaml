# Dual-arm humanoid upper body (paper 004 section 5.3: two 7-DoF arms, 14 joints): two KUKA LBR iiwa 14 arms
# (MuJoCo Menagerie kinematics and joint ranges, BSD-3-Clause, see DUAL_IIWA_LICENSE.txt) scaled 0.55 to a human arm
# and hanging from the shoulders. Velocity limits: the iiwa 14 R820 datasheet (85 85 100 75 130 135 135 deg/s).
# The paper's own joint limits belong to Nadine's different kinematics and are not used here.
# Command order: left j1..j7, right j1..j7 (rad). The right arm is the left one moved, not reflected: in a mirrored
# pose the joints about the arm's long axis (j1, j3, j5, j7) have opposite signs.
name: dual_iiwa
description: Dual-arm upper body, two 7-DoF KUKA iiwa 14 arms (scaled 0.55), 14 joints
mjcf: {package: dual_iiwa.xml}
joints:
  - {name: left_j1, actuator: left_a1, lower: -2.96706, upper: 2.96706, velocity: 1.4835}
  - {name: left_j2, actuator: left_a2, lower: -2.0944, upper: 2.0944, velocity: 1.4835}
  - {name: left_j3, actuator: left_a3, lower: -2.96706, upper: 2.96706, velocity: 1.7453}
  - {name: left_j4, actuator: left_a4, lower: -2.0944, upper: 2.0944, velocity: 1.3090}
  - {name: left_j5, actuator: left_a5, lower: -2.96706, upper: 2.96706, velocity: 2.2689}
  - {name: left_j6, actuator: left_a6, lower: -2.0944, upper: 2.0944, velocity: 2.3562}
  - {name: left_j7, actuator: left_a7, lower: -3.05433, upper: 3.05433, velocity: 2.3562}
  - {name: right_j1, actuator: right_a1, lower: -2.96706, upper: 2.96706, velocity: 1.4835}
  - {name: right_j2, actuator: right_a2, lower: -2.0944, upper: 2.0944, velocity: 1.4835}
  - {name: right_j3, actuator: right_a3, lower: -2.96706, upper: 2.96706, velocity: 1.7453}
  - {name: right_j4, actuator: right_a4, lower: -2.0944, upper: 2.0944, velocity: 1.3090}
  - {name: right_j5, actuator: right_a5, lower: -2.96706, upper: 2.96706, velocity: 2.2689}
  - {name: right_j6, actuator: right_a6, lower: -2.0944, upper: 2.0944, velocity: 2.3562}
  - {name: right_j7, actuator: right_a7, lower: -3.05433, upper: 3.05433, velocity: 2.3562}
neutral: {left_j2: 0.15, left_j4: -0.5, left_j6: 0.35, right_j2: 0.15, right_j4: -0.5, right_j6: 0.35, "*": 0.0}
reference: {left_j2: 0.15, left_j4: -0.5, left_j6: 0.35, right_j2: 0.15, right_j4: -0.5, right_j6: 0.35, "*": 0.0}
safe: {left_j2: 0.15, left_j4: -0.5, left_j6: 0.35, right_j2: 0.15, right_j4: -0.5, right_j6: 0.35, "*": 0.0}   # arms down, elbows bent (off the stretched-arm singularity)
view: {azimuth: 145, elevation: -12, distance: 2.1, lookat: [0.2, 0, 1.1]}   # 3/4 front view
