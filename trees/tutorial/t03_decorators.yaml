# t03: decorators change one child's result. The timeout fails an endless roll after
# 0.3 s, force_success turns that failure into success, and retry would try again.
version: 1
main: guarded
scene: empty
trees:
  guarded:
    sequence:
      children:
        - force_success:
            child:
              timeout:
                duration_s: 0.3
                child: {roll: {finger: B, speed_rad_s: 1.0}}
        - retry:
            num_failures: 2
            child: {wait: {duration_s: 0.1}}
        - delay: {duration_s: 0.2, child: {stop_rollers: {}}}
