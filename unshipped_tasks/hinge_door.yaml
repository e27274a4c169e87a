# NOT SHIPPED (run it with --tasks-dir unshipped_tasks): in the simulated runs the network
# never reports the handle on a door (0 of 13 scenes), and without one the free-edge pinch
# below is out of reach: a procedural microwave's or washer's door is hinged on its left,
# so its free edge faces the camera side and the hand would have to point back toward the
# arm (0 of 12 scenes plannable on the true geometry with the handles hidden). The check
# (yoeo_robot.simcheck.CRITERIA["hinge_door"]) passes with the true parts (--oracle: 5/5).
# Open a hinged door by 45 deg.
# Frame: the hinge_door's NPCS box: x parallel to the hinge, y from the hinge edge toward the
# free edge, z = outward normal of the outer face; opening is a positive rotation about +x.
name: hinge_door
description: Open a hinge_door 45 deg, by its handle when one is detected on it, else by pinching its free edge.
target_class: hinge_door
grasp:
  point: [0.0, 0.5, 0.0]        # middle of the free edge
  offset_m: [0.0, -0.012, 0.0]
  approach: [0.0, -1.0, 0.0]    # from beyond the free edge toward the hinge
  closing: [0.0, 0.0, 1.0]      # fingers pinch the door's thickness
handle:
  classes: [line_fixed_handle, round_fixed_handle]
  max_face_distance_m: 0.06
  face_margin_m: 0.02
  grasp:
    point: [0.0, 0.0, 0.0]
    approach: [0.0, 0.0, -1.0]  # toward the outer face
    closing: [0.0, 1.0, 0.0]
    closing_across_bar: true
pre_grasp_m: 0.10
motion:
  type: arc
  axis: joint
  angle_deg: 45
  direction: positive           # opening
gripper:
  before_approach: open
  at_grasp: close
  release: true
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
