# Roll closed-loop (paper Fig. 6A): as roll_open_loop, with the rolling speeds adjusted
# from the felt contact location: the rollers add a motion across the fingers that brings
# the contacts back mid-patch (target v_s = 0), and the gel's indentation refines the
# width the turning rate is computed from. Meanwhile the grip is adjusted from the base
# joints: centre_pinch presses harder from the finger the prism has been pushed towards,
# which keeps it on the hand's mid-plane as its corners pass the rollers.
version: 1
main: roll_closed_loop
scene: prism
scorer: prism_turn
description: turn the prism about its vertical axis by rolling, the rolling speeds centring the felt contact
blackboard:
  grip_force_n: 5.0
  pivot_rad: 1.53               # roller axes vertical to within the pivots' homing errors (2 deg): 1.57 would stop a pivot whose zero is off towards it at its 90 deg stop
  turn_rad_s: [0.0, 0.0, 1.0]   # about frame O's z: the vertical
  turn_duration_s: 6.0          # 0.95 revolutions if nothing slips; trrg-experiment runs longer
  centre_gain_1_s: 4.0          # rolling speed across the fingers per metre off centre
  pinch_stiffness_n_m: 300.0    # grip force split per metre the pinch is off the mid-plane
trees:
  roll_closed_loop:
    parallel:
      policy: success_on_one
      children:
        - feel_contact_location: {finger: A}
        - sequence:
            children:
              - pivot: {angle_rad: "{pivot_rad}", timeout_s: 3.0}
              - grasp: {force_n: "{grip_force_n}", timeout_s: 3.0}
              - parallel:
                  policy: success_on_one
                  children:
                    - centre_pinch: {stiffness_n_m: "{pinch_stiffness_n_m}"}
                    - hold_contact_centred:
                        name: turn
                        rotation_rad_s: "{turn_rad_s}"
                        centre: around
                        gain_1_s: "{centre_gain_1_s}"
                        integral_gain_1_s2: 0.0
                        duration_s: "{turn_duration_s}"
              - stop_rollers: {}
