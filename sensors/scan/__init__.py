"""Tactile scans: frames taken while a roller travels over a surface, made into one picture
of it (a flat strip, the paper's credit card) or into 3-D points (its cup).

Modules, one concept each: `patch_grid` (where each unwarped pixel is on the roller),
`samples` (a frame with the roller's angle when it was taken), `stacking` (frames placed
along the roller's travel, refined by cross-correlation), `marker_fill` (pixels under the
printed markers interpolated), `sharpening` (the relief made legible), `surface_points`
(depth pixels laid along the roller surface's normal), `pass_alignment` (passes of a
scan registered by cross-correlation), `ply` (point-cloud files), `rendering` (PNG
pictures of images and point clouds), `recording` (the `surface_scan` controller
behaviours call).
"""
