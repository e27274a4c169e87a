# Lift a hinged lid by 50 deg.
# Frame: the hinge_lid's NPCS box: x along the hinge, y from the hinge toward the free edge,
# z = outward normal of the top face; opening is a positive rotation about +x.
name: hinge_lid
description: Lift a hinge_lid 50 deg, pinching its free edge.
target_class: hinge_lid
grasp:
  point: [0.0, 0.5, 0.5]        # middle of the free edge, on the top face
  offset_m: [0.0, -0.012, -0.003]  # 1.2 cm in from the edge, 3 mm under the top face
  approach: [0.0, -1.0, 0.0]    # horizontally, toward the hinge
  closing: [0.0, 0.0, 1.0]      # fingers pinch the lid's thickness
pre_grasp_m: 0.10
motion:
  type: arc
  axis: joint                   # the hinge line
  angle_deg: 50
  direction: positive           # opening
gripper:
  before_approach: open
  at_grasp: close
  release: true
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
