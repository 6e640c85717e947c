# One 7-DoF arm with a parallel gripper on a table (the thesis's collaborative assembly, driven by task commands):
# a KUKA LBR iiwa 14 (MuJoCo Menagerie kinematics and joint ranges, BSD-3-Clause, see DUAL_IIWA_LICENSE.txt) scaled
# 0.6, capsules instead of meshes. Velocity limits: the iiwa 14 R820 datasheet. gripper: finger opening, m (0 closed).
name: assembly_arm
description: 7-DoF iiwa 14 arm (scaled 0.6) with a two-finger gripper, table, three parts and a fixture
mjcf: {package: assembly_arm.xml}
joints:
  - {name: j1, actuator: a1, lower: -2.96706, upper: 2.96706, velocity: 1.4835}
  - {name: j2, actuator: a2, lower: -2.0944, upper: 2.0944, velocity: 1.4835}
  - {name: j3, actuator: a3, lower: -2.96706, upper: 2.96706, velocity: 1.7453}
  - {name: j4, actuator: a4, lower: -2.0944, upper: 2.0944, velocity: 1.3090}
  - {name: j5, actuator: a5, lower: -2.96706, upper: 2.96706, velocity: 2.2689}
  - {name: j6, actuator: a6, lower: -2.0944, upper: 2.0944, velocity: 2.3562}
  - {name: j7, actuator: a7, lower: -3.05433, upper: 3.05433, velocity: 2.3562}
  - {name: gripper, actuator: gripper, lower: 0.0, upper: 0.04, velocity: 0.2}
coupling:
  - {joint: finger_r, follows: gripper, ratio: 1.0}
neutral: {j2: 0.6, j4: -1.4, j6: -0.9, gripper: 0.04, "*": 0.0}
reference: {j2: 0.6, j4: -1.4, j6: -0.9, gripper: 0.04, "*": 0.0}
safe: {j2: 0.6, j4: -1.4, j6: -0.9, gripper: 0.04, "*": 0.0}    # home: above the table, gripper open
view: {azimuth: 150, elevation: -25, distance: 1.6, lookat: [0.3, 0, 0.85]}
