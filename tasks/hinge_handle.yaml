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
