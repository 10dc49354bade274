# Screw a ball along a path in the plane of the rollers' axes and the fingers (the paper's
# sphere motion, in two dimensions).
#
# The ball turns about its way of travel as it goes. Along the rollers' axes both pivots
# stand at the angle that gives the pitch (advance per radian of turn; half-width x
# tan(pivot), from zero, it only turns, to infinity, `.inf`, it only slides), along the
# fingers both a right angle from there, and in between they part by twice the way's
# angle from the rollers' axes. `screw_along_path` follows the legs
# through the waypoints, tracking the ball from the rollers' measured motion with the
# felt contacts, and corrects the rolling towards the path.
version: 1
main: sphere_path
scene: sphere
scorer: sphere_path
description: screw a grasped ball along a 2-D path with a chosen pitch, following it by touch
blackboard:
  grip_force_n: 5.0
  lift_offset_m: [0.0, 0.0, 0.02]
  # [y, z] of frame O from the start: a V across both axes, each arm 26.6 deg off the
  # rollers' axes, out and back. A reversal keeps the pivots (the rollers only turn the
  # other way); the V's point turns them by 53 deg. Paths of many corners (a circle, a
  # wave) dragged the ball 4-9 mm off as the pivots turned (docs/results_notes.md).
  path_waypoints_m: [[0.005, 0.0025], [0.0, 0.0], [-0.005, 0.0025], [0.0, 0.0]]
  path_speed_m_s: 0.003
  path_pitch_m_per_rad: 0.008
  # rigid: the turn as the no-slip map commands it; touch: held at the command by the
  # rotation inferred from the contacts' motion (docs/results_notes.md compares the two)
  path_rotation_from: rigid
trees:
  sphere_path:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - screw_along_path:
            name: path
            waypoints_m: "{path_waypoints_m}"
            speed_m_s: "{path_speed_m_s}"
            pitch_m_per_rad: "{path_pitch_m_per_rad}"
            rotation_from: "{path_rotation_from}"
        - stop_rollers: {}
