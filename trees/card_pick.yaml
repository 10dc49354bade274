# Pick exactly one card off the top of a deck (the paper's card-picking demonstration).
#
# Roller A presses on the deck and drives the top cards towards finger B. While several
# cards slip together the shear on A stays low; when the stack separates and one card is
# left against the roller, the shear jumps: that transient is the signal to stop rolling,
# pinch the card between the rollers and lift it.
version: 1
main: card_pick
scene: card_deck
description: pick one card from a deck by rolling it and watching for the shear transient
blackboard:
  press_offset_m: [0.0, 0.0, -0.022]  # lowers roller A onto the deck
  roll_speed_rad_s: 1.5                # roller A while driving the top card
  transient_n_s: 20.0                  # shear transient that says one card is left
  pinch_force_n: 4.0
  lift_offset_m: [0.0, 0.0, 0.05]
trees:
  card_pick:
    sequence:
      children:
        - subtree: {id: press_on_deck, ports: {offset_m: "{press_offset_m}"}}
        - subtree: {id: drive_until_one_card, ports: {speed_rad_s: "{roll_speed_rad_s}", threshold_n_s: "{transient_n_s}"}}
        - grasp: {force_n: "{pinch_force_n}", timeout_s: 2.0}
        - subtree: {id: lift, ports: {offset_m: "{lift_offset_m}"}}

  press_on_deck:
    move_linear: {offset_m: "{offset_m}", speed_m_s: 0.05, timeout_s: 3.0}

  drive_until_one_card:
    parallel:
      policy: success_on_one
      children:
        - roll: {finger: A, speed_rad_s: "{speed_rad_s}"}
        - watch_shear_transient: {finger: A, threshold_n_s: "{threshold_n_s}", timeout_s: 5.0}

  lift:
    move_linear: {offset_m: "{offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
