"""Backends: the mock, the simulator and the hardware drivers behind the HAL.

The modules here are shared by the simulated backends, so that both behave alike:
`kinematic_arm` and `tcp_motion` (the UR5e TCP), `command_log`, `rate_limit`.
"""
