# t02: a parallel ticks all children every tick. With success_on_one it ends as soon as
# one child succeeds: here the wait, which stops the endless roll.
version: 1
main: roll_for_a_while
scene: empty
trees:
  roll_for_a_while:
    parallel:
      policy: success_on_one
      children:
        - roll: {finger: A, speed_rad_s: 1.5}
        - wait: {duration_s: 1.0}
