# Kinova Gen2 (JACO2) over USB through Kinova's SDK library, loaded with ctypes.
# The library is Kinova's and is not shipped: install the Gen2 SDK and point library_path
# at its USBCommandLayerUbuntu.so. USB permissions: drivers/99-kinova-gen2.rules.
type: kinova_usb
robot: j2n6s300
home_deg: null                     # null: the robot model's home pose
library_path: /opt/JACO2SDK/API/USBCommandLayerUbuntu.so
serial: null                       # arm serial number; null: the only arm plugged in
init_fingers_on_connect: false     # InitFingers() at connect (the fingers open fully)
finger_max: 6800.0                 # SDK finger units at full closure
home_mode: trajectory              # trajectory: checked joint move; firmware: MoveHome()
home_timeout_s: 30.0

# Safety: enforced by the driver below every caller. Every check is on by default.
safety:
  lower_deg: [null, 47.0, 19.0, null, null, null]     # null = continuous joint
  upper_deg: [null, 313.0, 341.0, null, null, null]
  joint_margin_deg: 2.0
  max_speed_deg_s: [36.0, 36.0, 36.0, 48.0, 48.0, 48.0]
  speed_scale: 1.0
  # no published acceleration limit; conservative: full speed in 0.3 s
  max_accel_deg_s2: [120.0, 120.0, 120.0, 160.0, 160.0, 160.0]
  max_step_deg: 0.6                # per 10 ms cycle (the speed cap's 0.36 deg applies)
  workspace:                       # tool centre box, robot base frame
    enabled: true
    min_m: [-0.85, -0.85, 0.0]
    max_m: [0.85, 0.85, 1.15]
  watchdog_ms: 50
  start_tolerance_deg: 2.0
  max_tracking_error_deg: 5.0
  braking_lag_ms: 60               # reaction time used by the braking envelope
  rest_speed_deg_s: 0.5            # after a stop, read the arm until every joint is slower ...
  rest_timeout_s: 1.0              # ... for at most this long; still moving: exit 6
  # Joint torque limit per joint [N m], checked every cycle against GetAngularForce (each
  # actuator's measured torque, gravity load included); over it the arm is stopped (exit 5,
  # reason torque). null: off, and it stays off until set. No figures are shipped: Kinova's
  # actuator ratings are not confirmed here. To set it, read the torques in the task's
  # poses (`yoeo-robot arm status --json`: extra.torque_nm; gravity alone is largest on
  # joints 2 and 3 with the arm stretched out) and give six values above them and below
  # the actuators' ratings (the physics model uses 30.5 N m for joints 1-3 and 6.8 N m for
  # 4-6, its limit 90 % of that). On, it costs one more SDK call per 10 ms cycle.
  max_torque_nm: null

control:
  kp_per_s: 6.0
  settle_s: 0.5
  settle_tolerance_deg: 0.05
  compliance:                     # the held part's motion yields to forces across its path
    enabled: true                 # (GetAngularForceGravityFree: set the firmware's payload
    gain_mm_s_per_n: 2.0          # for the mounted hand)
    deadband_n: 3.0
    max_offset_mm: 40.0           # the most the tool may leave the planned path
    max_speed_mm_s: 30.0
  guard:                          # the reach onto a grasp stops at contact
    enabled: true
    force_n: 8.0                  # growth of the tool force over the reach's start
    max_short_mm: 30.0            # stopped further from the grasp: exit 5 (reason contact)
    baseline_cycles: 5

gripper:
  timeout_s: 4.0
  force_close_speed_per_s: 0.6
  stall_s: 0.2
  stall_tolerance: 0.005
