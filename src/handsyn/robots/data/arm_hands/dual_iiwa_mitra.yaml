# Both arms of the dual-arm upper body (../dual_iiwa.yaml) with a Mitra hand on each: the right hand (../mitra.yaml)
# and its mirror image (../mitra_left.yaml) attached at the palm sites, over the box hands of dual_iiwa.xml.
# Command order: left j1..j7, right j1..j7, then left/thumb..left/pinky, right/thumb..right/pinky. Each robot arm
# follows the person's arm of its own side (the robot does what the person does, as if it were the person).
name: dual_iiwa_mitra
description: Dual-arm upper body (two iiwa 14 arms scaled 0.55) with a Mitra hand on each arm (14 + 5 + 5 joints)
arm: {robot: dual_iiwa}
sides:
  left:  {joints: "left_*", end_effector: left_palm, shoulder: left_link2, hand: mitra_left, mount: {pos: [0, 0, -0.045]}}
  right: {joints: "right_*", end_effector: right_palm, shoulder: right_link2, hand: mitra, mount: {pos: [0, 0, -0.045]}}
teleop: {reach_fraction: 0.85, min_height: 0.3}
view: {azimuth: 180, elevation: -10, distance: 2.2, lookat: [0.2, 0, 1.1]}
