# Block detection (the paper's Section II-A3 pipeline): HSV thresholds of its Table I (OpenCV units:
# H 0..180, S and V 0..255), median filter, contours, minAreaRect, area / shape / workspace filters.
# Orange's V ceiling is 255, not Table I's 200: a ceiling on brightness makes the class depend on the exposure (an
# auto exposure 8 % brighter put a lit orange face at V 207, and the cube went unseen); hue tells it from yellow.
hsv_thresholds:
  red:    {min: [150, 0, 0],    max: [185, 255, 255]}
  orange: {min: [5, 50, 100],   max: [15, 255, 255]}
  yellow: {min: [15, 100, 100], max: [35, 255, 255]}
  green:  {min: [60, 75, 50],   max: [85, 255, 255]}
  blue:   {min: [100, 25, 75],  max: [110, 255, 255]}
  violet: {min: [110, 50, 50],  max: [150, 255, 255]}
# Saturation floor applied to every colour (Table I's red and blue bands start at S 0 / 25, which would
# accept the grey arm and the white board).
min_saturation: 80
median_filter: 5
# Top-face edge lengths (mm) of the two cube sizes; a face is classified by the nearer one.
cube_edges: {small: 25.0, large: 38.0}
# Shape filters on the top face, measured in world mm on the face's plane.
min_rectangularity: 0.75     # contour area / its min-area rectangle (pixel staircase on 22 px faces ~0.85)
max_aspect: 1.35             # long / short side of the min-area rectangle
edge_tolerance: 0.25         # |side - nearest cube edge| / edge
min_area_mm2: 200.0
workspace_margin: 5.0        # mm inside the board edge
