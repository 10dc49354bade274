# Active mode (paper Fig. 4F iii): the rollers drive the object. The hand grasps the pen,
# lifts it off its posts and turns both rollers the same way: the fingers face each other,
# so their surfaces move in opposite directions at the contacts and spin the pen about its
# own axis.
version: 1
main: active_mode
scene: pen
scorer: roller_mode
description: the active roller mode - the rollers spin a grasped pen
blackboard:
  roller_mode: active
  grip_force_n: 4.0
  lift_offset_m: [0.0, 0.0, 0.02]
  roller_speed_rad_s: 2.0
  roll_duration_s: 1.5
trees:
  active_mode:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - roll:
            name: spin
            finger: both
            speed_rad_s: "{roller_speed_rad_s}"
            duration_s: "{roll_duration_s}"
        - stop_rollers: {}
