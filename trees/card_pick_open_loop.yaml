# card_pick.yaml without touch: the same reach, pinch and peel, but roller A rolls for a
# fixed time instead of until the shear step says one card is left, and nothing unloads
# the gels (that gives way to felt shear) before the hand backs out and lifts. The peel
# time is how long the closed loop peeled in seed 0 (0.7 s); decks differ in how many
# cards leave the pinch by then, docs/results_notes.md.
version: 1
main: card_pick_open_loop
scene: card_deck
scorer: card_pick
description: card_pick.yaml with tactile feedback off (the open-loop twin)
blackboard:
  reach_offset_m: [0.037, 0.0, 0.0]
  pinch_force_n: 4.0
  peel_speed_rad_s: -1.5
  peel_s: 0.7
  withdraw_offset_m: [-0.06, 0.0, 0.004]   # as card_pick.yaml backs out
  lift_offset_m: [0.0, 0.0, 0.03]
trees:
  card_pick_open_loop:
    sequence:
      children:
        - move_linear: {name: reach_deck_edge, offset_m: "{reach_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - grasp: {force_n: "{pinch_force_n}", timeout_s: 2.0}
        - parallel:
            name: peel_for_a_time
            policy: success_on_one
            children:
              - roll: {finger: A, speed_rad_s: "{peel_speed_rad_s}", duration_s: "{peel_s}"}
              - keep_roller_in_place: {finger: B}
        - stop_rollers: {}
        - move_linear: {name: withdraw, offset_m: "{withdraw_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
