# pen_rotate.yaml without touch: the same grasp, lift and spin, with the roller speeds set
# from the base joints alone and the contact left where it goes. The paper reports the
# object dropped shortly after starting; the simulated pen is not dropped within the spin
# but turns slow (its radius known from the base joints alone), docs/results_notes.md.
version: 1
main: pen_rotate_open_loop
scene: pen
scorer: pen_rotate
description: pen_rotate.yaml with tactile feedback off (the open-loop twin)
blackboard:
  grip_force_n: 5.0
  lift_offset_m: [0.0, 0.0, 0.08]   # clear of the posts as the pen swings about the grasp axis
  spin_rad_s: [0.0, 6.0, 0.0]
  spin_duration_s: 8.0
trees:
  pen_rotate_open_loop:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - set_object_twist: {name: spin, rotation_rad_s: "{spin_rad_s}", duration_s: "{spin_duration_s}"}
        - stop_rollers: {}
