# Regrasp open-loop (paper Fig. 6A): turn the prism on its support surface about its
# vertical axis by regrasping. Each cycle grips it, turns the wrist 0.3 rad, lets go and
# resets: the open hand turns back to where it started. The rollers never move; finger
# A's contact location is felt (and recorded by the scorer) but not used.
version: 1
main: regrasp_open_loop
scene: prism
scorer: prism_turn
description: turn the prism about its vertical axis by gripping, turning the wrist and letting go, without touch
blackboard:
  grip_force_n: 5.0
  pivot_rad: 1.53               # roller axes vertical (to the pivots' homing errors), as in the rolling conditions
  wrist_turn_rad: 0.3           # per regrasp, the paper's figure
  wrist_reset_rad: -0.3         # the open hand turns back to where it started
  wrist_speed_rad_s: 0.5
  open_position_m: 0.045        # each roller this far from the mid-plane: clears the prism's corners
  turn_duration_s: 6.0          # about 3 regrasps; trrg-experiment runs longer
trees:
  regrasp_open_loop:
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
                        - rotate_wrist:
                            angle_rad: "{wrist_turn_rad}"
                            speed_rad_s: "{wrist_speed_rad_s}"
                        - release: {position_m: "{open_position_m}"}
                        - rotate_wrist:
                            name: reset
                            angle_rad: "{wrist_reset_rad}"
                            speed_rad_s: "{wrist_speed_rad_s}"
