"""The hand's and the arm's limits: the numbers every layer checks commands against.

From the paper (Table 1 and Methods) for the hand; for the UR5e, kept below the
controller's maxima with the hand attached.
"""

from __future__ import annotations

import math

FINGERS = ("A", "B")
PIVOT_LIMIT_RAD = math.pi / 2
MAX_GRIP_FORCE_N = 68.3
MAX_GRIP_POSITION_M = 0.080  # each roller up to 80 mm from the hand's mid-plane (160 mm opening)
# A grip may aim this far past the mid-plane: a finger's zero is off by tenths of a millimetre
# on a built hand, so a force-limited squeeze aimed at the mid-plane could stop short, by
# position, on a sheet thinner than that; aimed past it, the force limit stops it.
GRIP_PAST_MIDPLANE_M = 0.002
MAX_ROLLER_SPEED_RAD_S = 10.0  # about 95 rpm, 0.2 m/s at the 20 mm roller surface

# UR5e limits for the TCP with the hand attached (kept below the controller's maxima).
MAX_TCP_SPEED_M_S = 1.0
MAX_TCP_ACCEL_M_S2 = 5.0
MAX_TCP_ROTATION_SPEED_RAD_S = math.pi  # the wrist joints turn at up to 180 deg/s
