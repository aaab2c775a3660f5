# The ROB 550 Armlab workspace (mm, world frame: origin at the arm base on the board surface, +x right seen
# from above, +y forward, +z up). Used by the simulator (board texture, tags) and by vision (calibration).
board:
  x_range: [-500.0, 500.0]
  y_range: [-175.0, 475.0]
  thickness: 12.0            # the board's top surface is z = 0
  grid_spacing: 50.0
  grid_line_width: 1.5
  colour: [0.92, 0.90, 0.86] # RGB in [0, 1]
  grid_colour: [0.35, 0.35, 0.35]

tags:
  family: tagStandard41h12   # or tag36h11
  size: 40.0                 # edge of the tag's black-white detection border (what solvePnP's tag size means)
  ids: [1, 2, 3, 4]
  # centres, z = 0; a tag's top edge faces +y (it reads upright in the overhead camera)
  positions:
    - [-250.0, -25.0]
    - [250.0, -25.0]
    - [250.0, 275.0]
    - [-250.0, 275.0]
