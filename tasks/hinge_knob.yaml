# Turn a knob by 90 deg.
# Frame: the hinge_knob's NPCS box: z = the rotation axis, pointing outward; the joint is
# revolute about z through the centre.
name: hinge_knob
description: Turn a hinge_knob 90 deg counter-clockwise as seen from the front.
target_class: hinge_knob
grasp:
  point: [0.0, 0.0, -0.5]       # the knob's base, on the face it stands on ...
  offset_m: [0.0, 0.0, 0.049]   # ... 4.9 cm out: the pre-shaped fingertips (4.7 cm ahead of
                                # the tool point) clear the face, the closed ones (3.2 cm
                                # ahead) take a knob taller than 1.7 cm by its outer part
  approach: [0.0, 0.0, -1.0]    # along its axis, toward the face
  closing: [1.0, 0.0, 0.0]
pre_grasp_m: 0.10
motion:
  type: arc
  axis: joint
  angle_deg: 90
  direction: positive           # counter-clockwise about the outward axis
gripper:
  before_approach: open
  at_grasp: close
  release: true
  preshape: 0.7                 # fingers part-closed: the open hand (21 cm) struck the face
  hold_fingers: 2               # a twist needs fingers opposed: one finger on the face is none
  recentre_m: 0.006             # finger 2 or 3 past the knob: grasp again 6 mm toward it
retreat_m: 0.10
speeds:
  contact_tool_speed_mps: 0.05
