"""Tactile signal processing: from raw roller-camera frames to `TactileFrame`s."""
