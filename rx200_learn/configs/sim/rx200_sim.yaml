# Physical parameters of the simulated RX200 (SI units where MuJoCo needs them, marked). Geometry (link lengths,
# limits) comes from rx200_learn/configs/robot/rx200.yaml; nothing here repeats it.
physics:
  timestep: 0.002            # s
  integrator: implicitfast
  cone: elliptic
  impratio: 10
  noslip_iterations: 0

# Dynamixel servos in position mode: a PD loop with velocity feed-forward (what a servo tracking its own
# time-based profile does), clipped at the stall torque. kp, kv give ~60 rad/s bandwidth, critically damped,
# for the joint inertias of the model (armature included); damping is the passive (back-EMF-like) part.
servos:
  kp:        {waist: 160.0, shoulder: 280.0, elbow: 120.0, wrist_angle: 26.0, wrist_rotate: 8.0}   # N m / rad
  kv:        {waist: 5.3, shoulder: 9.2, elbow: 4.0, wrist_angle: 0.86, wrist_rotate: 0.25}       # N m s / rad
  damping:   {waist: 0.05, shoulder: 0.1, elbow: 0.05, wrist_angle: 0.02, wrist_rotate: 0.01}     # N m s / rad
  torque:    {waist: 1.5, shoulder: 8.2, elbow: 4.1, wrist_angle: 1.5, wrist_rotate: 1.5}          # N m (shoulder: 2 x XM430)
  armature:  {waist: 0.01, shoulder: 0.02, elbow: 0.01, wrist_angle: 0.005, wrist_rotate: 0.002}   # kg m^2 (rotor)
  gravity_compensation: true
  # The servo's set-point profile (velocity limit from the robot config, acceleration = this factor times the
  # robot config's planning limit): planned moves are followed closely, target jumps are smoothed.
  profile_acceleration_factor: 2.0 # servos hold the arm's own weight (a position servo's integral action), within torque

# Link masses (kg), from the Interbotix description.
masses: {base: 0.766, shoulder: 0.258, upper_arm: 0.298, forearm: 0.259, wrist: 0.085, gripper: 0.073,
         gripper_bar: 0.034, finger: 0.016}

# The PWM-driven gripper: effort-limited fingers.
gripper:
  force: 12.0                # N, squeeze per finger when closed on an object
  kp: 3000.0                 # N / m, position gain toward the commanded jaw gap
  damping: 8.0               # N s / m
  pad_thickness: 6.0         # mm
  pad_friction: [1.4, 0.01, 0.0002]   # sliding, torsional (m), rolling (m)
  pad_condim: 4
