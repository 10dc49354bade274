# cable_trace.yaml without touch: the same grasp and traces, the rollers fed at the travel
# speed and the pivots left where they are. The paper reports the cable dropped almost
# immediately, pulled off the rollers by gravity.
version: 1
main: cable_trace_open_loop
scene: cable
scorer: cable_trace
description: cable_trace.yaml with tactile feedback off (the first open-loop twin)
blackboard:
  grip_force_n: 2.0
  trace_distance_m: 0.05
  trace_speed_m_s: 0.01
trees:
  cable_trace_open_loop:
    sequence:
      children:
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - trace_cable:
            name: towards_anchor
            direction: [0.0, -1.0, 0.0]
            anchor: ahead
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
            centre: false
        - trace_cable:
            name: away_from_anchor
            direction: [0.0, 1.0, 0.0]
            anchor: behind
            distance_m: "{trace_distance_m}"
            speed_m_s: "{trace_speed_m_s}"
            centre: false
