# The overhead RGB-D camera (an Intel RealSense L515 as in the Armlab paper). Pixels and mm.
colour:
  width: 1280
  height: 720
  # the paper's factory intrinsics K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]
  fx: 902.19
  fy: 902.39
  cx: 662.35
  cy: 372.23
# World -> camera transform (OpenCV camera: +z along the optical axis, +y down the image): the paper's solvePnP
# result H_cal (Section III-A). Its rotation is orthonormalised on load (the paper prints 4 digits). The camera
# sits near (-38, 344, 990) mm, looking down with a ~12 deg tilt toward the arm.
world_to_camera:
  - [0.9999, -0.0090, -0.0078, 48.64]
  - [-0.0070, -0.9765, 0.215, 122.74]
  - [-0.0096, -0.215, -0.9765, 1040.29]
  - [0.0, 0.0, 0.0, 1.0]
depth:
  # aligned to colour, uint16 mm; 0 = no return. sigma(z) = noise_at_1m * (z / 1000 mm)^2, plus dropouts.
  noise_at_1m: 1.5           # mm, 1-sigma per pixel
  edge_dropout: 0.3          # probability that a pixel on a depth edge (> edge_jump mm to a neighbour) reads 0
  edge_jump: 15.0            # mm
  random_dropout: 0.001      # probability that any pixel reads 0
  min_range: 250.0           # mm
  max_range: 9000.0          # mm
clip: {near: 100.0, far: 5000.0}   # mm, render clipping planes
