# cable_trace.yaml with the contact's place felt but its shear ignored: the pivots keep the
# cable mid-roller, the rollers feed it at the travel speed. The paper reports the hand
# travelling further this way, until the cable went slack and could not be traced.
version: 1
main: cable_trace_shear_open_loop
scene: cable
scorer: cable_trace
description: cable_trace.yaml with the contact felt but the shear ignored (the second open-loop twin)
blackboard:
  grip_force_n: 2.0
  trace_distance_m: 0.05
  trace_speed_m_s: 0.01
trees:
  cable_trace_shear_open_loop:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - trace_cable:
            name: towards_anchor
            direction: [0.0, -1.0, 0.0]
            anchor: ahead
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
        - trace_cable:
            name: away_from_anchor
            direction: [0.0, 1.0, 0.0]
            anchor: behind
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
