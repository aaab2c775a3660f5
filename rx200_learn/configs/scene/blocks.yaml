# Blocks of the Armlab course. Sizes in mm, masses in kg, colours as OpenCV HSV (H 0..180, S, V 0..255) chosen
# inside the paper's Table I bands.
cubes:
  large: {edge: 38.0, mass: 0.039}
  small: {edge: 25.0, mass: 0.0113}
colours:
  red:    [174, 220, 200]
  orange: [10, 230, 170]
  yellow: [26, 220, 235]
  green:  [70, 200, 160]
  blue:   [105, 220, 200]
  violet: [128, 150, 160]
# Distractor shapes (never to be reported as cubes). Sizes in mm.
distractors:
  arch: {length: 50.0, width: 25.0, height: 30.0, opening_width: 26.0, opening_height: 16.0, mass: 0.03}
  semicircle: {radius: 22.0, width: 25.0, mass: 0.02}
  cylinder: {radius: 16.0, height: 32.0, mass: 0.025}
friction: [0.7, 0.005, 0.0001]
