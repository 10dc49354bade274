# planar_reorient.yaml without touch: the same grasp, lift and spin, the roller speeds set
# from the base joints alone and the contacts left where they go.
version: 1
main: planar_reorient_open_loop
scene: planar_ellipse
scorer: planar_reorient
description: planar_reorient.yaml with tactile feedback off (the open-loop twin)
blackboard:
  grip_force_n: 6.0             # as planar_reorient.yaml
  lift_offset_m: [0.0, 0.0, 0.02]
  spin_rad_s: [0.0, 3.0, 0.0]
  spin_duration_s: 9.0
  spin_turns: 3.0
trees:
  planar_reorient_open_loop:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - set_object_twist: {name: spin, rotation_rad_s: "{spin_rad_s}", duration_s: "{spin_duration_s}"}
        - stop_rollers: {}
