# Static obstacles of the ETH/UCY scene zara2: convex polygons in world
# metres where no recorded track ever enters (a measurement of the tracks, not a copy).
# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry zara2
version: 1
scene: zara2
sources:  # sha256 of the all_data/ recordings measured
  crowds_zara02: 8a649d0f8c9ae75c87c4d23a85f892786b0aa30266e996c7be03e69dafff22ff
method: {margin: 0.4, min_width: 0.4, min_area: 0.2, simplify: 0.1, digits: 2}
extent: [-0.36, -0.27, 15.56, 13.94]  # of the tracks
clearance: 0.39  # m every track keeps from every polygon
obstacles:
  - {kind: polygon, points: [[1.64, -0.17], [3.54, -0.14], [3.57, 0.3], [2.25, 1.74], [1.57, -0.02]]}
  - {kind: polygon, points: [[4.6, -0.17], [6.19, -0.12], [5.44, 1.43], [4.87, 0.69], [4.51, -0.04]]}
  - {kind: polygon, points: [[12.01, -0.17], [15.41, -0.16], [14.67, 2.16], [13.94, 3.11], [12.48, 3.16], [11.73, 0.28]]}
  - {kind: polygon, points: [[15.41, -0.16], [15.45, 2.21], [14.67, 2.16]]}
  - {kind: polygon, points: [[3.57, 0.3], [3.98, 1.16], [3.57, 3.19], [2.52, 3.04], [2.25, 1.74]]}
  - {kind: polygon, points: [[7.56, 1.09], [8.13, 2.73], [6.85, 2.63], [6.78, 2.49]]}
  - {kind: polygon, points: [[3.98, 1.16], [4.83, 2.43], [4.56, 2.94], [3.57, 3.19]]}
  - {kind: polygon, points: [[10.75, 7.94], [11.41, 8.05], [11.89, 8.59], [10.19, 8.9], [9.8, 8.34]]}
  - {kind: polygon, points: [[11.89, 8.59], [12.55, 11.42], [10.26, 10.05], [10.19, 8.9]]}
  - {kind: polygon, points: [[8.83, 8.93], [9.21, 9.27], [9.22, 12.43], [-0.18, 13.84], [6.26, 9.47], [6.71, 9.19]]}
  - {kind: polygon, points: [[5.09, 8.99], [6.26, 9.47], [-0.18, 13.84], [0.54, 10.71], [2.92, 9.38]]}
  - {kind: polygon, points: [[2.18, 9.22], [2.92, 9.38], [0.54, 10.71], [1.23, 9.43], [1.47, 9.35]]}
  - {kind: polygon, points: [[10.26, 10.05], [12.55, 11.42], [12.27, 13.77], [10.2, 12.37]]}
  - {kind: polygon, points: [[15.42, 10.64], [15.44, 13.8], [14.66, 12.47], [14.58, 10.67]]}
  - {kind: polygon, points: [[0.54, 10.71], [-0.18, 13.84], [0.22, 10.83]]}
  - {kind: polygon, points: [[-0.26, 10.8], [0.22, 10.83], [-0.18, 13.84]]}
  - {kind: polygon, points: [[10.2, 12.37], [12.27, 13.77], [9.83, 12.78]]}
  - {kind: polygon, points: [[9.22, 12.43], [9.45, 12.73], [-0.18, 13.84]]}
  - {kind: polygon, points: [[14.66, 12.47], [15.44, 13.8], [14.45, 12.74]]}
  - {kind: polygon, points: [[9.45, 12.73], [9.83, 12.78], [12.27, 13.77], [-0.18, 13.84]]}
  - {kind: polygon, points: [[14.45, 12.74], [15.44, 13.8], [13.95, 13.82], [13.93, 12.89]]}
