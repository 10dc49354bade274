# What `trrg-trials --all` runs, and what docs/results.md shows: every task's closed-loop
# tree with its open-loop twins on the same scenes and seeds, then the paper's claims,
# each judged from the figures of one tree (pooled over its scenes).
#
#   trrg-trials --all --seeds 100 --workers 2 --markdown docs/results.md
version: 1
trees_folder: ../trees    # the tree files below are in it
preface: >-
  How each task's failures failed, what the simulator lacks for the paper's open-loop
  failures, the targets and the earlier measurements on the nominal hand:
  [results_notes.md](results_notes.md). Every closed-loop row and the contact-only cable
  twin ran the perception of 5cef809 (the photometric network fitted on the flat gel too,
  its reading of an unchanged gel taken off every slope; 1cdf479, e41d69e, 3c51313,
  1ddc426 and beffdd3 run it unchanged; at 1ddc426 card_pick backs out rising 4 mm, not 6;
  at beffdd3 planar_reorient and its twin grasp with 6 N, not 5, and both ran again). The
  other open-loop twins read no touch, which that change does not reach.
tuned_on_seeds: [0, 49]   # tune trees on these; the table gives the others' rate apart
tasks:
  - task: card_pick
    closed_loop: card_pick.yaml
    open_loop: [card_pick_open_loop.yaml]
  - task: pen_rotate
    closed_loop: pen_rotate.yaml
    open_loop: [pen_rotate_open_loop.yaml]
  - task: pen_axis
    closed_loop: pen_rotate.yaml
    scorer: pen_axis          # the same runs (run once) judged by the felt axis against the true one
  - task: planar_reorient
    closed_loop: planar_reorient.yaml
    open_loop: [planar_reorient_open_loop.yaml]
    scenes: [planar_ellipse, planar_irregular_a, planar_irregular_b]
  - task: sphere_screw
    closed_loop: sphere_screw.yaml
    open_loop: [sphere_screw_open_loop.yaml]
  - task: sphere_path
    closed_loop: sphere_path.yaml
  - task: cable_trace
    closed_loop: cable_trace.yaml
    open_loop: [cable_trace_shear_open_loop.yaml, cable_trace_open_loop.yaml]

claims:
  - claim: one card picked off the deck by watching the shear transient
    source: "Card picking: sudden changes in the shear force indicate that only one card is left in grasp"
    task: card_pick
    rate_at_least: 0.95
    note: "seeds 11 and 92 lift two cards: on seed 11 the step fires with the second card still in the pinch; backing out rising 6 mm instead of 4 pressed the stack left under the top card onto roller A and took it too, on seeds 0, 22 and 25 (docs/simulator.md)"
  - claim: the pen kept rotating at a set speed, robust to external disturbances
    source: "Cylindrical object rotation: the controller is robust even in the presence of external disturbances"
    task: pen_rotate
    rate_at_least: 0.95
    note: "the rollers turn 1/cos^2 of the felt swing faster, the median of 0.2 s of it (docs/results_notes.md)"
  - claim: the contact's principal axis gives the pen's long axis
    source: "the principal axis indicates the long axis of the pen"
    task: pen_axis
    rate_at_least: 0.95
    note: "of the nine misjudged (5.0-7.0 deg at 95 % of the samples, 5 allowed), five have both rollers turned 1.1-1.7 deg together by their pivots' zero errors, which the encoders do not see and no touch can (a pivot homing closer than the +-2 deg drawn would), and four are crossed 2.4-3.6 deg, which screws and tilts the pen; finger B's photometric bias at rest (42/50 on seeds 50-99 before) is mended (docs/results_notes.md)"
  - claim: planar objects of unknown outline kept spinning
    source: "Planar object reorientation: the control method can adapt to complex and unknown 2D geometries"
    task: planar_reorient
    rate_at_least: 0.95
    note: "pooled over the three outlines, grasped with 6 N; at 5 N the ellipse alone was held in 93 of 100, slipping as its width grew again after its narrowest phase (docs/results_notes.md)"
  - claim: without feedback the pen is dropped shortly after the start
    source: "also run in open-loop without the sensor feedback, and the grasped objects were dropped shortly after the experiment began"
    task: pen_rotate
    tree: pen_rotate_open_loop.yaml
    rate_at_most: 0.2
    failures_say: dropped
    note: "the simulated pen creeps less than a real one along the fingers: most of the twin's failures are a rate off its target, few a drop (docs/simulator.md)"
  - claim: without feedback the planar objects are dropped shortly after the start
    source: "the grasped objects were dropped shortly after the experiment began"
    task: planar_reorient
    tree: planar_reorient_open_loop.yaml
    rate_at_most: 0.2
    failures_say: dropped
    note: "the simulator has what drops it (the base-joint zeros with the gels' errors walk the disc along the grasp axis, where the closed loop's centre_pinch holds it) but on most seeds too weakly to drop it within the run (docs/simulator.md)"
  - claim: the sphere screwed along a line at a set pitch
    source: "Changing angle between the rollers enables setting the screw pitch from zero to infinity"
    task: sphere_screw
    rate_at_least: 0.95
  - claim: the sphere follows a trajectory in the plane
    source: "this task attempts to move the object along pre-defined trajectories in the operational space"
    task: sphere_path
    rate_at_least: 0.95
    note: "the shipped path is a V; squares, circles and waves drag the ball 4.7-19.9 mm off (docs/results_notes.md)"
  - claim: the cable traced toward and away from its anchor with contact and shear
    source: "Using both the contact location and shear force information, the cable could be traversed without fail"
    task: cable_trace
    rate_at_least: 0.95
  - claim: with the contact alone the cable eventually goes slack
    source: "The second case tracks the contact location but ignores the shear information ... the cable eventually became slack"
    task: cable_trace
    tree: cable_trace_shear_open_loop.yaml
    rate_at_most: 0.2
    failures_say: slack
  - claim: without feedback the cable is dropped almost at once
    source: "The first case does not use any sensor feedback, which results in the cable being dropped almost immediately due to gravity"
    task: cable_trace
    tree: cable_trace_open_loop.yaml
    rate_at_most: 0.2
    failures_say: dropped
    note: "unsteered, the simulated cable's contact does not walk off the roller: the blind twin goes slack instead (docs/results_notes.md)"
