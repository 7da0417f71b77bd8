# Static obstacles of the ETH/UCY scene hotel: convex polygons in world
# metres where no recorded track ever enters (a measurement of the tracks, not a copy).
# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry hotel
version: 1
scene: hotel
sources:  # sha256 of the all_data/ recordings measured
  biwi_hotel: 9caa771bb9153d6b809dd0916b6f86761b641e6bbb15e766c1de3133fbbb7fcf
method: {margin: 0.4, min_width: 0.4, min_area: 0.2, simplify: 0.1, digits: 2}
extent: [-3.25, -10.31, 4.35, 4.31]  # of the tracks
clearance: 0.39  # m every track keeps from every polygon
obstacles:
  - {kind: polygon, points: [[-3.06, -10.21], [-2.44, -9.7], [-2.34, -9.13], [-2.7, -8.6], [-3.05, -8.51], [-3.15, -8.61]]}
  - {kind: polygon, points: [[-3.06, -10.21], [-2.23, -10.11], [-2.44, -9.7]]}
  - {kind: polygon, points: [[-1.56, -10.21], [-0.59, -9.76], [-0.37, -9.41], [-0.79, -8.48], [-1.31, -8.92]]}
  - {kind: polygon, points: [[-1.56, -10.21], [-0.58, -10.15], [-0.59, -9.76]]}
  - {kind: polygon, points: [[-0.37, -9.41], [-0.41, -7.57], [-0.59, -7.35], [-0.75, -7.4], [-0.87, -7.83], [-0.79, -8.48]]}
  - {kind: polygon, points: [[-2.98, -7.52], [-2.52, -6.98], [-2.54, -6.75], [-3.14, -7.07], [-3.14, -7.49]]}
  - {kind: polygon, points: [[-2.98, -5.59], [-2.62, -5.25], [-2.79, -4.66], [-3.15, -5.52]]}
  - {kind: polygon, points: [[-3.15, -5.52], [-2.79, -4.66], [-2.56, -3.81], [-3.06, -3.63]]}
  - {kind: polygon, points: [[-2.99, -1.6], [-2.76, -1.43], [-2.78, -0.79], [-3.15, -1.51]]}
  - {kind: polygon, points: [[-3.15, -1.51], [-2.78, -0.79], [-2.47, -0.04], [-3.05, 0.17]]}
  - {kind: polygon, points: [[-2.78, -0.79], [-2.29, -0.45], [-2.47, -0.04]]}
  - {kind: polygon, points: [[-2.99, 0.91], [-2.49, 1.17], [-3.06, 1.59], [-3.15, 0.98]]}
  - {kind: polygon, points: [[-3.06, 2.71], [-2.88, 2.86], [-2.89, 4.21], [-3.15, 4.12]]}
  - {kind: polygon, points: [[-1.8, 3.2], [-1.28, 3.77], [-1.31, 4.13], [-1.93, 4.21]]}
