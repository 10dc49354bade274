# t01: a sequence runs its children in order; the run succeeds when the last one does.
version: 1
main: spin_then_rest
scene: empty
trees:
  spin_then_rest:
    sequence:
      children:
        - roll: {finger: A, speed_rad_s: 2.0, duration_s: 0.5}
        - wait: {duration_s: 0.2}
        - roll: {finger: both, speed_rad_s: "90 deg/s", angle_rad: "45 deg", opposite: true}
