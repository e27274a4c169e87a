# NOT SHIPPED (run it with --tasks-dir unshipped_tasks): the network never finds a button
# (seg IoU 0 %: a button is 5-7 of a view's 2048 points; 0 of 9 simulated scenes). The check
# is yoeo_robot.simcheck.CRITERIA["slider_button"].
# Press a button by 3 mm with the closed hand: a full stroke of an appliance push button
# (their caps travel 1.5-4 mm; the procedural buttons travel 1.2-6.4 mm).
# Frame: the slider_button's NPCS box: z = outward normal of the button face; the joint is
# prismatic along -z (pressing).
name: slider_button
description: Press a slider_button 3 mm with the closed fingers.
target_class: slider_button
grasp:
  point: [0.0, 0.0, 0.5]        # centre of the button face
  approach: [0.0, 0.0, -1.0]
  closing: [1.0, 0.0, 0.0]
pre_grasp_m: 0.08
motion:
  type: line
  axis: joint                   # -z: into the button
  distance_m: 0.003             # = yoeo_robot.simcheck.BUTTON_PRESS_M (the check needs 90 %)
gripper:
  before_approach: close        # a fist presses, open fingers would not
  at_grasp: none
  release: false
retreat_m: 0.08
speeds:
  contact_tool_speed_mps: 0.02
