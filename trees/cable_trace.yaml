# Trace a cable towards its anchor and back (the paper's cable manipulation, Fig. 5D).
#
# The cable runs from an anchor across the grasp; the hand is tilted so that the rollers,
# at pivots of +60/-60 deg, feed it horizontally with their axes vertical. `trace_cable`
# moves the arm along that line while the rollers feed the cable through at the same
# speed the other way, so the cable stays where it is and the hand runs along it. Touch
# closes two loops: the pivots steer the contact back to the rollers' mid-length as
# gravity and the cable's bends walk it off, and the feed is trimmed so the felt pull
# towards the anchor stays at `tension_n` (the cable taut, not dragged). The felt shear is
# tared when the first trace starts; the second reuses that tare.
version: 1
main: cable_trace
scene: cable
scorer: cable_trace
description: trace an anchored cable both ways, holding it mid-roller and taut by touch
blackboard:
  grip_force_n: 2.0
  trace_distance_m: 0.05
  trace_speed_m_s: 0.01
  tension_n: 0.5
trees:
  cable_trace:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - trace_cable:
            name: towards_anchor
            direction: [0.0, -1.0, 0.0]   # base frame: towards the anchor
            anchor: ahead
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
            tension_n: "{tension_n}"
        - trace_cable:
            name: away_from_anchor
            direction: [0.0, 1.0, 0.0]
            anchor: behind
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
            tension_n: "{tension_n}"
