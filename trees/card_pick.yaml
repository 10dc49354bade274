# Pick exactly one card off a deck (the paper's card-picking demonstration).
#
# The hand lies on its side in front of the deck: roller A below the cards' overhanging
# edge, roller B above. It reaches in and pinches the edge, then roller A pushes the cards
# under the top one back into the deck while B holds still, and the arm follows finger B
# so that the top card stays at its height as the cards under it leave the pinch. The
# cards slip at their weakest interface, a few at a time, and the shear on A stays at the
# card-on-card friction; once only the top card is left between the rollers, A pushes on
# a card that B grips, and the shear steps up to about twice its level while cards slid
# (1.6-1.7 times on some imperfect hands: tuned on seeds 0-19 of the imperfect hand, where
# 1.55 and 1.4 both pick one card in 19 of 20 and 1.7 misses the step in 2 of the first 10).
# That step, once it has lasted, is the signal to stop rolling. A's push is still stored
# in both gels, sheared along the finger opposite ways (0.9 mm each in seed 2); backing
# out so loaded, the top card presses on the next (about 0.2 N, ten times its weight) and
# drags it out too. So roller B first gives way to the shear it feels, which lets both
# gels down to under 0.2 mm; then the hand backs out with the one card (its edge rising
# 4 mm as it leaves) and lifts it. A 6 mm rise pressed the cards left under the top one onto
# roller A, whose barrel the bottom card still touched, and carried them out: one card in 46
# of seeds 0-49, against 49 for a rise of 4 mm or of 2 mm and 46 for none.
version: 1
main: card_pick
scene: card_deck
scorer: card_pick   # how trrg-trials judges a run: exactly one card held at the end
description: pick one card from a deck by peeling the others back and watching for the shear transient
blackboard:
  reach_offset_m: [0.037, 0.0, 0.0]     # until the cards' edge is between the rollers
  pinch_force_n: 4.0
  peel_speed_rad_s: -1.5                 # roller A's surface moves into the deck
  settle_s: 0.1                          # the shear's rise as the rolling starts is no event
  step_ratio: 1.55                       # shear step (x its level while cards slide) that says one card is left
  step_hold_s: 0.1                       # ... and lasts this long (a stack tipping as cards leave it spikes for a frame or two)
  peel_timeout_s: 8.0
  unload_admittance_rad_s_n: 0.3         # roller B's give per newton of shear it feels
  unload_s: 0.3
  withdraw_offset_m: [-0.06, 0.0, 0.004]   # back out, rising 4 mm
  lift_offset_m: [0.0, 0.0, 0.03]
trees:
  card_pick:
    sequence:
      children:
        - move_linear: {name: reach_deck_edge, offset_m: "{reach_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - grasp: {force_n: "{pinch_force_n}", timeout_s: 2.0}
        - subtree: {id: peel_until_one_card, ports: {speed_rad_s: "{peel_speed_rad_s}", settle_s: "{settle_s}", rise_ratio: "{step_ratio}", hold_s: "{step_hold_s}", timeout_s: "{peel_timeout_s}"}}
        - stop_rollers: {}
        - reactive_roller: {name: unload_gels, finger: B, admittance_rad_s_n: "{unload_admittance_rad_s_n}", duration_s: "{unload_s}"}
        - stop_rollers: {}
        - move_linear: {name: withdraw, offset_m: "{withdraw_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - move_linear: {name: lift, offset_m: "{lift_offset_m}", speed_m_s: 0.05, timeout_s: 3.0}

  peel_until_one_card:
    parallel:
      policy: success_on_one
      children:
        - roll: {finger: A, speed_rad_s: "{speed_rad_s}"}
        - keep_roller_in_place: {finger: B}   # the top card stays at its height as the cards under it leave
        - watch_shear_transient: {finger: A, rise_ratio: "{rise_ratio}", hold_s: "{hold_s}", window_s: 0.3, rise_s: 0.15, settle_s: "{settle_s}", timeout_s: "{timeout_s}"}
