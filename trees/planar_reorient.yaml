# Keep a flat object of unknown outline spinning about a horizontal axis (the paper's planar
# object reorientation).
#
# The disc stands on two posts between the open fingers, its faces across the rollers'
# axes; the rollers grasp its rim and turn it about their axes. Its outline is not round:
# as it turns, the width the fingers grip changes and the contacts slide round the rollers
# and off the grasp axis, pushing the disc out. Touch holds the contacts mid-patch, moving
# the disc back along the fingers and along the rollers as they drift, and the half-width
# (from the base joints and the indentation) sets the roller speed for the rate. The
# fingers opening and closing with the width push the disc along the grasp axis too;
# centre_pinch splits the squeeze to keep it on the hand's mid-plane.
version: 1
main: planar_reorient
scene: planar_ellipse
scorer: planar_reorient
description: keep a planar object of unknown outline spinning about a horizontal axis by touch
blackboard:
  # 6 N, not 5: as the ellipse widens again after its narrowest phase the fingers open
  # 5 mm in 0.2 s, the contacts' force sags below the servos' and they slip
  # (docs/results_notes.md). Pressing harder in proportion to the felt shear ran away: the
  # shear there is the rollers' own, and grows with the squeeze.
  grip_force_n: 6.0
  lift_offset_m: [0.0, 0.0, 0.02]
  spin_rad_s: [0.0, 3.0, 0.0]   # about the rollers' axes
  spin_duration_s: 9.0          # 27 rad: over 4 turns
  spin_turns: 3.0               # what the task asks for
  # Gently: the contacts of a non-round outline move round the rollers as it turns by
  # themselves, and pushing them back hard (gain 4, integral 4) threw irregular_b out.
  centre_gain_1_s: 1.0          # correcting velocity per metre the contacts are off centre
  centre_integral_gain_1_s2: 0.0
  # rigid: the rollers' speed from the no-slip map; touch: the rate held by the rotation
  # inferred from the contacts' motion (docs/results_notes.md compares the two)
  spin_rotation_from: rigid
  pinch_stiffness_n_m: 300.0     # grip force split per metre the disc is off the mid-plane
  pinch_damping_n_s_m: 30.0      # ... and per metre per second it moves along the grasp axis
trees:
  planar_reorient:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - parallel:
            policy: success_on_one
            children:
              - centre_pinch: {stiffness_n_m: "{pinch_stiffness_n_m}", damping_n_s_m: "{pinch_damping_n_s_m}"}
              - hold_contact_centred:
                  name: spin
                  rotation_rad_s: "{spin_rad_s}"
                  centre: both
                  gain_1_s: "{centre_gain_1_s}"
                  integral_gain_1_s2: "{centre_integral_gain_1_s2}"
                  rotation_from: "{spin_rotation_from}"
                  duration_s: "{spin_duration_s}"
        - stop_rollers: {}
