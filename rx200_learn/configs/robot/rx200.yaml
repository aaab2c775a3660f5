# ReactorX-200 (RX200) model. Millimetres and radians. World frame: origin at the arm base on the board,
# +x right seen from above, +y forward, +z up. Sources: the Armlab paper (Section II-B) and
# ../shared/reference/rx200-facts.md (Interbotix description). The loader checks that M and the screw axes
# agree with link_lengths (every screw point q and M's translation are derived from them), so nothing here
# can drift apart silently.
name: rx200
joint_names: [waist, shoulder, elbow, wrist_angle, wrist_rotate]

link_lengths:
  shoulder_height: 103.91     # board -> shoulder axis (z)
  upper_arm_rise: 200.0       # shoulder axis -> elbow axis, vertical part
  upper_arm_forward: 50.0     # shoulder axis -> elbow axis, forward part (diagonal 205.73)
  forearm: 200.0              # elbow axis -> wrist pitch axis (horizontal at home)
  wrist_to_tool: 174.15       # wrist pitch axis -> fingertip tool point (the paper's tool point)

# Home configuration of the tool frame (all joints 0): the paper's M.
home_matrix:
  - [1.0, 0.0, 0.0, 0.0]
  - [0.0, 1.0, 0.0, 424.15]
  - [0.0, 0.0, 1.0, 303.91]
  - [0.0, 0.0, 0.0, 1.0]

# Space-frame screw axes S = (w, v) with v = -w x q, as in the paper (one row per joint).
screw_axes:
  - [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]           # waist
  - [-1.0, 0.0, 0.0, 0.0, -103.91, 0.0]      # shoulder
  - [-1.0, 0.0, 0.0, 0.0, -303.91, 50.0]     # elbow
  - [-1.0, 0.0, 0.0, 0.0, -303.91, 250.0]    # wrist_angle
  - [0.0, 1.0, 0.0, -303.91, 0.0, 0.0]       # wrist_rotate

# Interbotix description (rad).
joint_limits:
  waist: [-3.141582654, 3.141582654]
  shoulder: [-1.88496, 1.97222]
  elbow: [-1.88496, 1.62316]
  wrist_angle: [-1.74533, 2.14675]
  wrist_rotate: [-3.141582654, 3.141582654]

# rad/s. The servos reach about pi rad/s unloaded; the shoulder is effort-limited (URDF: 1 rad/s).
velocity_limits:
  waist: 3.14159
  shoulder: 1.0
  elbow: 3.14159
  wrist_angle: 3.14159
  wrist_rotate: 3.14159

# rad/s^2, for the fast motion profile. Conservative values for loaded XL/XM430 servos.
acceleration_limits:
  waist: 8.0
  shoulder: 4.0
  elbow: 8.0
  wrist_angle: 10.0
  wrist_rotate: 10.0

sleep_pose: [0.0, -1.80, 1.55, 0.8, 0.0]

# Parallel gripper: each finger slides finger_travel mm from the gripper centre line; its pad face is
# pad_inset mm inside the finger frame, so jaw gap = 2 * (finger - pad_inset): 12 mm closed, 56 mm open.
# The normalised gripper command used everywhere (sim and real arm) is 0 = closed, 1 = open, linear in gap.
gripper:
  finger_travel: [15.0, 37.0]
  pad_inset: 9.0
  pad_size: [33.0, 29.0]
  jaw_gap: [12.0, 56.0]

# The paper's motion-timing rule (Section II-C1): move time proportional to the largest joint change,
# acceleration time 1/6 of the move time, at least 2 s.
motion:
  seconds_per_radian: 2.0
  accel_fraction: 0.16666667
  min_move_time: 2.0
