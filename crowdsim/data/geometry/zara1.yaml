# Static obstacles of the ETH/UCY scene zara1: convex polygons in world
# metres where no recorded track ever enters (a measurement of the tracks, not a copy).
# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry zara1
version: 1
scene: zara1
sources:  # sha256 of the all_data/ recordings measured
  crowds_zara01: 1147a1962a09abfb86f28c6cddcac862e095a0cf129b3016385b69eacdd09d85
method: {margin: 0.4, min_width: 0.4, min_area: 0.2, simplify: 0.1, digits: 2}
extent: [-0.14, -0.37, 15.48, 12.39]  # of the tracks
clearance: 0.39  # m every track keeps from every polygon
obstacles:
  - {kind: polygon, points: [[0.65, -0.27], [6.47, -0.27], [6.57, -0.17], [6.09, 1.19], [5.11, 2.07], [1.15, 0.65], [0.57, -0.13]]}
  - {kind: polygon, points: [[9.8, -0.27], [10.26, -0.23], [10.91, 0.64], [11.46, 1.97], [11.19, 1.92], [9.73, -0.11]]}
  - {kind: polygon, points: [[11.71, -0.27], [15.34, -0.25], [14.87, 1.88], [13.4, 1.92], [11.78, 0.13], [11.62, -0.16]]}
  - {kind: polygon, points: [[15.34, -0.25], [15.36, 2.0], [14.87, 1.88]]}
  - {kind: polygon, points: [[8.01, 0.45], [9.04, 2.02], [7.72, 2.15], [6.93, 2.14], [6.85, 2.01]]}
  - {kind: polygon, points: [[1.15, 0.65], [5.11, 2.07], [1.71, 1.93]]}
  - {kind: polygon, points: [[0.13, 0.96], [0.46, 1.85], [-0.03, 1.75], [-0.04, 1.01]]}
  - {kind: polygon, points: [[11.53, 6.76], [11.73, 6.95], [11.5, 12.29], [8.35, 7.5], [9.82, 6.85]]}
  - {kind: polygon, points: [[8.35, 7.5], [11.5, 12.29], [6.29, 8.06], [6.82, 7.55]]}
  - {kind: polygon, points: [[14.38, 7.67], [14.87, 7.98], [14.22, 9.31], [14.25, 7.74]]}
  - {kind: polygon, points: [[15.31, 7.87], [15.38, 12.22], [14.49, 10.98], [14.22, 9.31], [14.87, 7.98]]}
  - {kind: polygon, points: [[6.29, 8.06], [11.5, 12.29], [0.04, 12.29], [0.49, 9.93], [1.45, 8.17]]}
  - {kind: polygon, points: [[0.49, 9.93], [0.04, 12.29], [0.06, 10.13]]}
  - {kind: polygon, points: [[14.49, 10.98], [15.38, 12.22], [14.35, 11.29]]}
  - {kind: polygon, points: [[14.35, 11.29], [15.38, 12.22], [13.89, 12.19], [13.94, 11.49]]}
