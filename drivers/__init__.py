"""Backends: the mock, the simulator and the hardware drivers behind the HAL."""
