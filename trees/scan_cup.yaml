# Scan a transparent cup on its turntable into a point cloud (the paper's Fig. 5D-F).
#
# The hand goes up towards the cup's lip and closes on it. Then, scan_cycles times (twice
# by default): the rollers roll 45 mm down the cup while the arm lowers the hand with
# them (so nothing slips), the pivots tilt 5 deg, and the rollers roll back up with the
# arm. The tilted rollers' surface moves a little round the cup as well as up it, so the
# cup screws round on its turntable by traverse x tan(5 deg) / radius on every way up
# (6 deg for a 37 mm cup), and the next pass overlaps the last. On the way up the rollers
# turn 1 / cos(5 deg) further and faster than on the way down, so that their surface's
# climb matches the arm's 45 mm: turned as far as on the way down, they climbed 0.17 mm
# less than the hand each cycle, and the scan, placed by the rollers' travel, crept down
# the cup by that much a cycle (11 mm over the whole cup). Roller A's sensor
# records all along; each touched pixel is laid along the roller's normal and placed by
# the roller's travel, the passes are aligned by cross-correlation and wrapped onto the
# cylinder the grip measures (scans/cup.ply, the unrolled relief scans/cup.png, the
# points' render scans/cup_cloud.png). More cycles cover more of the cup (the scene's logo
# is within 30 deg of roller A); 66 go all the way round seed 9's 40 mm cup:
# `trrg-run trees/scan_cup.yaml --seed 9 --set scan_cycles=66` (docs/experiments.md).
version: 1
main: scan_cup
scene: cup_turntable
scorer: scan_cup   # the points against the cup's true surface: Chamfer distance, coverage
description: roll down and up a cup on a turntable, screwing it round a little each pass, while roller A's sensor builds its point cloud
blackboard:
  grip_force_n: 6.0
  to_lip_m: [0.0, 0.0, 0.025]         # from the cup's mid-height towards its lip
  down_speed_rad_s: 0.75              # 15 mm/s at the roller's middle: 0.5 mm a frame
  up_speed_rad_s: -0.7529             # down_speed / cos(tilt): climbs 15 mm/s at the tilt
  up_angle_rad: 2.2587                # traverse_angle / cos(tilt): climbs 45 mm at the tilt
  hand_speed_m_s: 0.015               # the same, so the rollers do not slip on the cup
  traverse_angle_rad: 2.25            # 45 mm down the cup (20 mm roller radius): past its logo
  down_m: [0.0, 0.0, -0.045]
  up_m: [0.0, 0.0, 0.045]
  tilt_rad: 0.0873                    # 5 deg
  scan_cycles: 2                      # each adds about 6 deg of the cup
  scan_dir: scans
trees:
  scan_cup:
    sequence:
      children:
        - move_linear: {name: up_to_the_lip, offset_m: "{to_lip_m}", speed_m_s: 0.05, timeout_s: 3.0}
        - grasp: {force_n: "{grip_force_n}", timeout_s: 2.0}
        - parallel:
            name: scan_in_passes
            policy: success_on_one
            children:
              - record_scan: {finger: A, scan: cup, new_pass_on_reverse: true}
              - repeat:
                  num_success: "{scan_cycles}"
                  child:
                    sequence:
                      name: down_and_up
                      children:
                        - pivot: {angle_rad: 0.0, timeout_s: 2.0}
                        - subtree: {id: traverse, ports: {speed_rad_s: "{down_speed_rad_s}", angle_rad: "{traverse_angle_rad}", offset_m: "{down_m}", hand_speed_m_s: "{hand_speed_m_s}"}}
                        - pivot: {angle_rad: "{tilt_rad}", timeout_s: 2.0}
                        - subtree: {id: traverse, ports: {speed_rad_s: "{up_speed_rad_s}", angle_rad: "{up_angle_rad}", offset_m: "{up_m}", hand_speed_m_s: "{hand_speed_m_s}"}}
        - stop_rollers: {}
        - pivot: {angle_rad: 0.0, timeout_s: 2.0}
        - write_scan: {scan: cup, kind: surface, output_dir: "{scan_dir}"}

  traverse:   # the rollers roll along the cup and the arm moves the hand with them
    parallel:
      children:
        - roll: {finger: both, opposite: true, speed_rad_s: "{speed_rad_s}", angle_rad: "{angle_rad}"}
        - move_linear: {offset_m: "{offset_m}", speed_m_s: "{hand_speed_m_s}", timeout_s: 5.0}
