# Mock arm: a simulated Kinova Gen2 j2n6s300 (dry runs, tests, benchmarks).
# Angles in degrees, as Kinova writes them; the driver works in radians inside.
type: mock
robot: j2n6s300            # robot model: forward kinematics (workspace box, tool pose), home
home_deg: null             # null: the robot model's home pose

# Safety: enforced by the driver below every caller. Every check is on by default.
safety:
  # joint position limits; null = continuous joint (j2n6s300: joints 1, 4, 5, 6)
  lower_deg: [null, 47.0, 19.0, null, null, null]
  upper_deg: [null, 313.0, 341.0, null, null, null]
  joint_margin_deg: 2.0            # planned positions must stay this far inside the limits
  max_speed_deg_s: [36.0, 36.0, 36.0, 48.0, 48.0, 48.0]  # Kinova's published maxima
  speed_scale: 1.0                 # fraction of max_speed_deg_s allowed (0, 1]
  # Kinova publishes no acceleration limit; this conservative cap reaches full speed in 0.3 s
  max_accel_deg_s2: [120.0, 120.0, 120.0, 160.0, 160.0, 160.0]
  max_step_deg: 0.6                # largest joint change per 10 ms cycle; the smaller of
                                   # this and the speed cap's (36 deg/s: 0.36 deg) applies
  workspace:                       # tool centre must stay in this box (robot base frame)
    enabled: true
    min_m: [-0.85, -0.85, 0.0]     # z = 0: the plane the base stands on (the table)
    max_m: [0.85, 0.85, 1.15]
  watchdog_ms: 50                  # no fresh command within this long during motion: stop
  start_tolerance_deg: 2.0         # a trajectory must start this close to the arm's position
  max_tracking_error_deg: 5.0      # larger plan-vs-measured error during motion: stop (fault)
  braking_lag_ms: 60               # the arm keeps its speed this long after a command:
                                   # the braking envelope before each joint limit allows for it
  rest_speed_deg_s: 0.5            # after a stop, read the arm until every joint is slower ...
  rest_timeout_s: 1.0              # ... for at most this long; still moving: exit 6

# Streaming loop at 100 Hz: velocity = planned qd + kp * (planned q - measured q), clipped.
control:
  kp_per_s: 6.0                    # position-correction gain [1/s]
  settle_s: 0.5                    # after the last sample, hold the goal at most this long
  settle_tolerance_deg: 0.05       # ... or until every joint is this close
  compliance:                      # the held part's motion yields to forces across its path
    enabled: true                  # (backends with gravity-free torques only: the physics
    gain_mm_s_per_n: 2.0           # world, kinova_usb; this mock arm runs it stiff)
    deadband_n: 3.0
    max_offset_mm: 40.0
    max_speed_mm_s: 30.0
  guard:                           # the reach onto a grasp stops at contact (same backends)
    enabled: true
    force_n: 8.0
    max_short_mm: 30.0
    baseline_cycles: 5

gripper:                           # closure: 0 open, 1 closed
  timeout_s: 4.0
  force_close_speed_per_s: 0.6     # "force" mode: close at this rate until the fingers stall
  stall_s: 0.2                     # no progress for this long = contact
  stall_tolerance: 0.005            # less movement than this in stall_s = stopped (a held part lets two fingers creep the third back)

mock:
  simulated_clock: false           # true: simulated time, faster than real time (tests)
  time_constant_s: 0.04            # first-order velocity response of each joint
  actuator_accel_deg_s2: 600.0     # the simulated actuators' own acceleration bound
  fifo_size: 2000                  # trajectory FIFO of the arm (points)
  fifo_policy: reject              # reject | block: what a full FIFO does with a new point
  consume_every_ticks: 1           # > 1: a slow consumer, one point per N ticks (fills the FIFO)
  serial: mock                     # names the arm's lock (real clock) and its calibration
  initial_deg: null                # start pose; null: home
  finger_speed_per_s: 0.7          # fingers: closure change per second
  object_closure: null             # fingers meet an object at this closure (null: nothing)
  position_noise_deg: 0.0          # std of the simulated encoder noise
  seed: 0
  faults:                          # fault injection, all off
    disconnect_after_commands: null
    stall_feedback_after_reads: null
    stall_feedback_s: 0.2
    joint_error_after_commands: null
    joint_error_joint: 2
