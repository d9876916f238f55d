# analysis/beyond/placement.py: regulate_6dof_4_sources, worst-case authority x1.159
sources:
  layout: !CustomPositions
    positions: [
      [-0.000476855, -0.060922590, 0.079298238],
      [-0.099990690, 0.001026882, 0.000898591],
      [0.099756247, 0.003824310, -0.005836597],
      [-0.068736802, -0.072611309, 0.001688165]
    ]
