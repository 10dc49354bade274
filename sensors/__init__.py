"""Tactile signal processing: from raw roller-camera frames to `TactileFrame`s.

The per-frame stages, in the order `pipeline.py` runs them: `unwarp.py` (raw frame to the
roller's surface), `reference.py` (the no-contact background from the encoder band),
`photometric/` (colour change to depth), `poisson.py` (slopes to depth), `markers/`
(marker detection, geometry and tracking), `contact.py` (contact features), `parallax.py` (the
markers' apparent motion under indentation), `shear.py`, `forces.py` (millimetres to
newtons) and `transient.py` (the shear transient); `roller_print.py` holds the printed
rotor's published facts. `tactile_sensor.py` is the `tactile` sensor, `plugin.py`
registers it, and `calibration/` makes and reads the calibration the stages load.
"""
