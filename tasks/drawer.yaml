# Pull a drawer open by 0.20 m.
# Frames: the slider_drawer's NPCS box (scene-format spec): x along the front, y up,
# z = pull direction (outward normal of the front panel, front face at z = +ez/2).
# Points are fractions of the box extents; offsets in metres; directions unit vectors.
name: drawer
description: Pull a slider_drawer 0.20 m, by its handle when one is detected on its front, else by the front panel's top edge.
target_class: slider_drawer
# No handle: pinch the front panel's top edge from above, 1.5 cm down and 1 cm behind the face.
grasp:
  point: [0.0, 0.5, 0.5]
  offset_m: [0.0, -0.015, -0.01]
  approach: [0.0, -1.0, 0.0]   # straight down onto the edge
  closing: [0.0, 0.0, 1.0]     # fingers close front-to-back across the panel
# A handle whose centre lies within 6 cm of the front face plane: grasp its centre.
handle:
  classes: [line_fixed_handle, round_fixed_handle]
  max_face_distance_m: 0.06
  face_margin_m: 0.02
  grasp:
    point: [0.0, 0.0, 0.0]     # handle box centre (fractions of the handle's extents)
    approach: [0.0, 0.0, -1.0] # toward the front face
    closing: [0.0, 1.0, 0.0]   # vertical for a horizontal bar ...
    closing_across_bar: true   # ... and always across a line handle's bar
    # the pre-shaped fingertips reach 4.7 cm beyond the tool point (3.8 cm + their 0.9 cm
    # radius): stand 5.2 cm off the front so they do not land on it
    face_clearance_m: 0.052
pre_grasp_m: 0.10
motion:
  type: line
  axis: joint                  # the drawer's prismatic axis (+z)
  distance_m: 0.20
gripper:
  before_approach: open
  at_grasp: close
  release: true
  preshape: 0.7                # fingers part-closed: inside the planner's finger cylinder
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
  velocity_scale: 0.8
  acceleration_scale: 0.8
