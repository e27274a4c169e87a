# Lift a hinged lid by 50 deg.
# Frame: the hinge_lid's NPCS box: x along the hinge, y from the hinge toward the free edge,
# z = outward normal of the top face; opening is a positive rotation about +x.
name: hinge_lid
description: Lift a hinge_lid 50 deg by its handle when one is detected on it, else pinching its free edge.
target_class: hinge_lid
grasp:
  point: [0.0, 0.5, 0.5]        # middle of the free edge, on the top face
  offset_m: [0.0, -0.012, -0.003]  # 1.2 cm in from the edge, 3 mm under the top face
  approach: [0.0, -1.0, 0.0]    # horizontally, toward the hinge
  closing: [0.0, 0.0, 1.0]      # fingers pinch the lid's thickness
# A handle on the lid (on its top or its front edge): grasp it, approaching the face it
# stands on, the hand standing off that face so the pre-shaped fingertips clear it. The
# pinch above needs a finger under the lid, which the box's wall leaves no room for.
handle:
  classes: [line_fixed_handle, round_fixed_handle]
  faces: [+z, +y]               # on the top or the free edge (not a side handle of the box)
  max_face_distance_m: 0.06
  face_margin_m: 0.02
  # The simulated scenes keep lids carrying such a handle: a flush lid's free edge leaves
  # the fingers no room under it (docs/physics.md), so no grasp of this hand lifts it.
  required_in_sim: true
  grasp:
    point: [0.0, 0.0, 0.0]      # handle box centre
    approach: [0.0, 0.0, -1.0]  # (replaced by the face the handle stands on)
    approach_from_face: true
    closing: [0.0, 1.0, 0.0]    # front-to-back for a knob on the top ...
    closing_across_bar: true    # ... and across a line handle's bar
    face_clearance_m: 0.040     # the pre-shaped fingertips reach 4.7 cm beyond the tool point:
                                # they meet the face as the pads close round the handle's root
                                # (physics, seeds 8100 + 8500: 0.052 m 42, 0.048 m 44, 0.040 m 46
                                # of 60; fewer hands losing a small knob as the lift starts)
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
  preshape: 0.7                 # fingers part-closed: inside the planner's finger cylinder
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
