# KUKA LBR iiwa 14 R820, 7 joints: an arm alone (no hand), the arm of the arm + hand robots in arm_hands/.
# The MJCF is NOT shipped with handsyn: MuJoCo Menagerie kuka_iiwa_14/iiwa14.xml (BSD-3-Clause, from Drake; see the
# LICENSE beside it), found in a folder of $HANDSYN_ROBOT_MODELS (e.g. ../shared/data/robot_arms) or by --mjcf.
# Limits: the MJCF's joint ranges; velocity limits: the iiwa 14 R820 datasheet (85 85 100 75 130 135 135 deg/s).
name: iiwa14
description: KUKA LBR iiwa 14 R820 arm, 7 joints (MuJoCo Menagerie model)
mjcf: {search: kuka_iiwa_14/iiwa14.xml}
joints:
  - {name: joint1, actuator: actuator1, lower: -2.96706, upper: 2.96706, velocity: 1.4835}
  - {name: joint2, actuator: actuator2, lower: -2.0944, upper: 2.0944, velocity: 1.4835}
  - {name: joint3, actuator: actuator3, lower: -2.96706, upper: 2.96706, velocity: 1.7453}
  - {name: joint4, actuator: actuator4, lower: -2.0944, upper: 2.0944, velocity: 1.3090}
  - {name: joint5, actuator: actuator5, lower: -2.96706, upper: 2.96706, velocity: 2.2689}
  - {name: joint6, actuator: actuator6, lower: -2.0944, upper: 2.0944, velocity: 2.3562}
  - {name: joint7, actuator: actuator7, lower: -3.05433, upper: 3.05433, velocity: 2.3562}
# ready pose: elbow bent, flange forward at shoulder height (off the stretched-arm singularity)
neutral: {joint2: 0.6, joint4: -1.2, joint6: 0.6, "*": 0.0}
reference: {joint2: 0.6, joint4: -1.2, joint6: 0.6, "*": 0.0}
safe: {joint2: 0.35, joint4: -1.6, joint6: 0.5, "*": 0.0}   # folded in front of the base, nothing stretched out
view: {azimuth: 150, elevation: -15, distance: 2.2, lookat: [0.35, 0, 0.6]}
