# An arm with a hand on it, composed with MuJoCo's MjSpec from two robot descriptions: the iiwa14 arm
# (../iiwa14.yaml; its MJCF from MuJoCo Menagerie, found via $HANDSYN_ROBOT_MODELS) and the packaged Mitra hand
# (../mitra.yaml), whose root body is attached at the arm's flange site. Command order: the arm's 7 joints, then
# the hand's 5. The arm tracks the person's wrist and palm (handsyn.robots.arm_qp), the hand keeps its own mapping.
name: iiwa_mitra
description: KUKA iiwa 14 arm with the Mitra hand at its flange (7 + 5 joints)
arm:
  robot: iiwa14
  end_effector: attachment_site   # the flange site: the hand's root body is attached here
  base: [0, 0, 0.7]              # on a 0.7 m pedestal: a person's hanging arm maps above the floor
  shoulder: link2                 # the arm's shoulder (joint 2 axis): the person's shoulder is mapped here
hand: mitra
mount: {body: palm, pos: [0, 0, 0.035], euler: [0, 0, 0]}   # the palm in the flange frame (m, rad): fingers along the flange axis
teleop:
  reach_fraction: 0.85     # the person's straight arm reaches this fraction of the robot's reach
  min_height: 0.3         # targets stay this far above the floor (the pedestal top is at 0.7 m), m
view: {azimuth: 160, elevation: -15, distance: 2.4, lookat: [0.35, 0, 1.0]}
