# Roll open-loop (paper Fig. 6A): turn the prism on its support surface about its vertical
# axis by rolling alone. The roller axes are turned vertical, the grip closes and the
# rollers turn it at a commanded rate from the base joints' width, without touch; finger
# A's contact location is felt (and recorded by the scorer) but not used.
version: 1
main: roll_open_loop
scene: prism
scorer: prism_turn
description: turn the prism about its vertical axis by rolling, without touch
blackboard:
  grip_force_n: 5.0
  pivot_rad: 1.53               # roller axes vertical to within the pivots' homing errors (2 deg): 1.57 would stop a pivot whose zero is off towards it at its 90 deg stop
  turn_rad_s: [0.0, 0.0, 1.0]   # about frame O's z: the vertical
  turn_duration_s: 6.0          # 0.95 revolutions if nothing slips; trrg-experiment runs longer
trees:
  roll_open_loop:
    parallel:
      policy: success_on_one
      children:
        - feel_contact_location: {finger: A}
        - sequence:
            children:
              - pivot: {angle_rad: "{pivot_rad}", timeout_s: 3.0}
              - grasp: {force_n: "{grip_force_n}", timeout_s: 3.0}
              - set_object_twist:
                  name: turn
                  rotation_rad_s: "{turn_rad_s}"
                  duration_s: "{turn_duration_s}"
              - stop_rollers: {}
