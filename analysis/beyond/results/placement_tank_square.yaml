# analysis/beyond/placement.py: square_copper_tank, worst-case authority x27.57
sources:
  layout: !CustomPositions
    positions: [
      [0.035869675, 0.041778487, -0.080000000],
      [-0.042576830, 0.057874664, -0.080000000],
      [-0.026529586, -0.021084431, -0.080000000],
      [0.050521574, -0.042604999, -0.080000000]
    ]
