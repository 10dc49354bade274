# A library of small trees for t04; imported paths are relative to the importing file.
version: 1
trees:
  spin:
    roll: {finger: A, speed_rad_s: "{speed}", duration_s: 0.25}
