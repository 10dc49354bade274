# Grasping mode (paper Fig. 4F i): the rollers' 331:1 gearboxes cannot be back-driven, so
# a locked roller holds by friction whatever pulls on it. The hand pinches the anchored
# cable and pulls 15 mm away from the anchor with the rollers left locked: the rollers do
# not turn, the cable does not pay out, and its pull on the rollers grows.
version: 1
main: grasping_mode
scene: cable
scorer: roller_mode
description: the grasping roller mode - locked rollers hold a pulled cable by friction
blackboard:
  roller_mode: grasping
  grip_force_n: 2.0
  pull_offset_m: [0.0, 0.015, 0.0]   # away from the anchor
  pull_speed_m_s: 0.005
trees:
  grasping_mode:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear:
            name: pull
            offset_m: "{pull_offset_m}"
            speed_m_s: "{pull_speed_m_s}"
            timeout_s: 6.0
