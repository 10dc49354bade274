# Screw a ball along the rollers' axes and back (the paper's sphere screw motion).
#
# With both pivots at the same angle the rollers cross, and rolling them moves the ball
# along their axes while turning it about the same line: a screw whose pitch, half-width
# x tan(pivot), runs from zero (pivots at 0: it only turns) to infinity (at 90 deg: it only
# slides). `screw_object` sets the pivots for the pitch asked for and follows the path
# through the waypoints; the ball's position is felt as the contacts' place along the
# rollers, and the rolling is corrected towards the path.
version: 1
main: sphere_screw
scene: sphere
scorer: sphere_screw
description: screw a grasped ball along a path with a chosen pitch, following it by touch
blackboard:
  grip_force_n: 5.0
  lift_offset_m: [0.0, 0.0, 0.02]
  screw_waypoints_m: [0.010, -0.010, 0.0]   # along the rollers' axes, from the start
  screw_speed_m_s: 0.005
  screw_pitch_m_per_rad: 0.008
trees:
  sphere_screw:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - screw_object:
            name: screw
            waypoints_m: "{screw_waypoints_m}"
            speed_m_s: "{screw_speed_m_s}"
            pitch_m_per_rad: "{screw_pitch_m_per_rad}"
        - stop_rollers: {}
