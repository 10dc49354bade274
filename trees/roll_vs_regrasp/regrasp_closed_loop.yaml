# Regrasp closed-loop (paper Fig. 6A): as regrasp_open_loop, and while the wrist turns the
# rollers fine-tune the grip from touch: they roll the prism across the fingers (the
# roller axes are vertical) so that the felt contacts stay mid-patch, v_s = 0. Each
# regrasp then starts from a centred prism instead of one that has walked off.
version: 1
main: regrasp_closed_loop
scene: prism
scorer: prism_turn
description: turn the prism about its vertical axis by regrasping, the rollers centring the felt contact while the wrist turns
blackboard:
  grip_force_n: 5.0
  pivot_rad: 1.53               # roller axes vertical (to the pivots' homing errors), as in the rolling conditions
  wrist_turn_rad: 0.3           # per regrasp, the paper's figure
  wrist_reset_rad: -0.3         # the open hand turns back to where it started
  wrist_speed_rad_s: 0.5
  open_position_m: 0.045        # each roller this far from the mid-plane: clears the prism's corners
  centre_gain_1_s: 4.0          # rolling speed across the fingers per metre off centre
  turn_duration_s: 6.0          # about 3 regrasps; trrg-experiment runs longer
trees:
  regrasp_closed_loop:
    parallel:
      policy: success_on_one    # the regrasps go on until the feeling ends
      children:
        - feel_contact_location: {finger: A, duration_s: "{turn_duration_s}"}
        - sequence:
            children:
              - pivot: {angle_rad: "{pivot_rad}", timeout_s: 3.0}
              - repeat:
                  num_success: -1          # until the run time is up
                  child:
                    sequence:
                      name: regrasp
                      children:
                        - grasp: {force_n: "{grip_force_n}", timeout_s: 3.0}
                        - parallel:
                            name: turn_and_centre
                            policy: success_on_one
                            children:
                              - rotate_wrist:
                                  angle_rad: "{wrist_turn_rad}"
                                  speed_rad_s: "{wrist_speed_rad_s}"
                              - hold_contact_centred:
                                  name: fine_tune
                                  centre: around
                                  gain_1_s: "{centre_gain_1_s}"
                                  integral_gain_1_s2: 0.0
                                  lost_after_s: 1.0
                        - stop_rollers: {}
                        - release: {position_m: "{open_position_m}"}
                        - rotate_wrist:
                            name: reset
                            angle_rad: "{wrist_reset_rad}"
                            speed_rad_s: "{wrist_speed_rad_s}"
