# Raise a bucket-style handle by 30 deg.
# Frame: the hinge_handle's NPCS box: x along the line through both pivots, z from the pivot
# line toward the grip (apex); the joint is parallel to x through (0, 0, -ez/2).
name: hinge_handle
description: Raise a hinge_handle 30 deg, grasping its apex.
target_class: hinge_handle
grasp:
  point: [0.0, 0.0, 0.5]        # the apex
  offset_m: [0.0, 0.0, 0.015]   # 1.5 cm outside it: the bar lies inside the closing
                                # fingers, not at the palm (physics, dev seeds: 16 -> 21 of 30)
  # Folded flat, the handle lies level around the bucket, about 1 cm off its wall under the
  # lip: the hand stands 2.5 cm outside the apex, so that the fingertips close round the bar
  # short of the wall (physics, dev seeds 9300: folded 1 of 9 at 1.5 cm, joint 4 over its
  # torque limit with the fingertips pressing the wall; 8 of 8 at 2.5 cm, where standing
  # handles went from 21 of 21 to 18 of 22)
  level_offset_m: [0.0, 0.0, 0.025]
  level_within_deg: 20
  approach: [0.0, 0.0, -1.0]    # from outside the arch toward the pivot line
  closing: [0.0, 1.0, 0.0]      # across the bar
pre_grasp_m: 0.10
motion:
  type: arc
  axis: joint
  angle_deg: 30
  direction: up                 # the sense that lifts the apex
gripper:
  before_approach: open
  at_grasp: close
  release: true
  preshape: 0.7                 # fingers part-closed: inside the planner's finger cylinder
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
