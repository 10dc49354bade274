# sphere_screw.yaml without touch: the same path, followed by counting on the commanded
# rolling alone (its position dead-reckoned), as a robot without tactile sensing would.
version: 1
main: sphere_screw_open_loop
scene: sphere
scorer: sphere_screw
description: sphere_screw.yaml with tactile feedback off (the open-loop twin)
blackboard:
  grip_force_n: 5.0
  lift_offset_m: [0.0, 0.0, 0.02]
  screw_waypoints_m: [0.010, -0.010, 0.0]   # along the rollers' axes, from the start
  screw_speed_m_s: 0.005
  screw_pitch_m_per_rad: 0.008
trees:
  sphere_screw_open_loop:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - screw_object:
            name: screw
            waypoints_m: "{screw_waypoints_m}"
            speed_m_s: "{screw_speed_m_s}"
            pitch_m_per_rad: "{screw_pitch_m_per_rad}"
            use_touch: false
        - stop_rollers: {}
