# The iiwa14 arm with the LEAP hand (../leap_right.yaml; both MJCFs from MuJoCo Menagerie, found via
# $HANDSYN_ROBOT_MODELS = the robot_hands and robot_arms folders) attached at the flange site.
name: iiwa_leap
description: KUKA iiwa 14 arm with the LEAP right hand at its flange (7 + 16 joints)
arm:
  robot: iiwa14
  end_effector: attachment_site
  base: [0, 0, 0.7]
  shoulder: link2
hand: leap_right
mount: {pos: [-0.0187, 0.0224, 0.09], euler: [0, -1.5708, 0]}   # fingers along the flange axis, the wrist at the flange
teleop: {reach_fraction: 0.85, min_height: 0.3}
view: {azimuth: 160, elevation: -15, distance: 2.4, lookat: [0.35, 0, 1.0]}
