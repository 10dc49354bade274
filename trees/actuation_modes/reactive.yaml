# Reactive mode (paper Fig. 4F ii): software back-driving. The same pull as grasping.yaml,
# with each roller turned at a speed proportional to the shear it feels around it: the
# surfaces move with the cable, the rollers pay it out, and the pull stays small.
version: 1
main: reactive_mode
scene: cable
scorer: roller_mode
description: the reactive roller mode - rollers give way to the shear of a pulled cable
blackboard:
  roller_mode: reactive
  grip_force_n: 2.0
  pull_offset_m: [0.0, 0.015, 0.0]   # away from the anchor
  pull_speed_m_s: 0.005
trees:
  reactive_mode:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - parallel:
            policy: success_on_one   # done when the pull is
            children:
              - move_linear:
                  name: pull
                  offset_m: "{pull_offset_m}"
                  speed_m_s: "{pull_speed_m_s}"
                  timeout_s: 6.0
              - reactive_roller: {finger: A}
              - reactive_roller: {finger: B}
