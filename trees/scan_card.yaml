# Scan a credit card's embossed digits by rolling it between the rollers (the paper's
# Fig. 5A-C).
#
# The card stands in its holder between the open rollers, its digits towards roller A.
# The rollers close on it and turn opposite ways, feeding it up out of the holder while A's
# sensor records; each frame's band round the contact line is stacked where the roller's
# angle says the card has moved, refined by cross-correlation, the markers filled and the
# relief sharpened into one picture (scans/card.png, with the raw and filled stacks, a
# height-field point cloud and its render beside it). The rollers are barrels (20 mm
# radius at mid-length, 16 mm at the ends), so a flat face only touches them near their
# middle: the harder they press, the more of the digit line the gel feels (12 N presses
# it 0.8 mm and the digits are felt some 12 mm either side of the deepest point; the 4-7
# N that a grasp by width left on the 0.8 mm card, 8-10 mm).
version: 1
main: scan_card
scene: credit_card
scorer: scan_card   # the picture against the card's true relief: correlation, digits read
description: feed a credit card between the rollers while roller A's sensor stacks a picture of its embossed digits
blackboard:
  grip_force_n: 12.0        # 0.8 mm into the 1.5 mm gel
  feed_speed_rad_s: 0.3     # 6 mm/s at the roller's middle: 0.2 mm of card per camera frame
  feed_angle_rad: 0.9       # 18 mm: every digit line the scene draws passes the contact line
  scan_dir: scans
trees:
  scan_card:
    sequence:
      children:
        # each finger closes until it presses grip_force_n; the press is given time to build
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - wait: {duration_s: 0.5}
        - parallel:
            name: feed_while_scanning
            policy: success_on_one
            children:
              - record_scan: {finger: A, scan: card}
              - roll: {name: feed_up, finger: both, opposite: true, speed_rad_s: "{feed_speed_rad_s}", angle_rad: "{feed_angle_rad}"}
        - stop_rollers: {}
        - write_scan: {scan: card, kind: strip, output_dir: "{scan_dir}"}
