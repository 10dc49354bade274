# Spin a pen about its long axis at a commanded rate (the paper's cylindrical object rotation).
#
# The pen lies on two posts between the open fingers, its axis along the rollers'. The hand
# grasps and lifts it, then both rollers turn the same way so the pen spins in place. Left
# alone the contact wanders as the pen swings about the grasp axis (on the real hand the
# pen creeps along the fingers and falls out); here the sensed contact is held at the
# middle of both sensing patches, correcting the rolling from touch. The
# pen's radius, which sets the roller speed for the commanded rate, is the base joints'
# half-width plus the gel's sensed indentation. As the pen swings off the rollers' axes
# (the felt long axis) it turns slower for the same rolling, as cos^2 of the swing on the
# simulator (docs/results_notes.md): the rollers turn that much faster.
version: 1
main: pen_rotate
scene: pen
scorer: pen_rotate
description: spin a grasped pen at a commanded rate, holding the contact centred by touch
blackboard:
  grip_force_n: 5.0
  lift_offset_m: [0.0, 0.0, 0.08]   # clear of the posts as the pen swings about the grasp axis
  spin_rad_s: [0.0, 6.0, 0.0]   # about the pen's axis, y of frame O
  spin_duration_s: 8.0
  centre_gain_1_s: 2.0          # correcting velocity per metre the contact is off centre
  swing_cosine_exponent: 2.0    # the simulated pen's spin falls as cos^2 of its swing
  centre_integral_gain_1_s2: 2.0  # at 4 and 4 the trims dipped the spin past 10 % (17/20)
trees:
  pen_rotate:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - hold_contact_centred:
            name: spin
            rotation_rad_s: "{spin_rad_s}"
            centre: around
            gain_1_s: "{centre_gain_1_s}"
            integral_gain_1_s2: "{centre_integral_gain_1_s2}"
            swing_compensation: true
            swing_cosine_exponent: "{swing_cosine_exponent}"
            duration_s: "{spin_duration_s}"
        - stop_rollers: {}
