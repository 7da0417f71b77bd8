# Static obstacles of the ETH/UCY scene eth: convex polygons in world
# metres where no recorded track ever enters (a measurement of the tracks, not a copy).
# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry eth
version: 1
scene: eth
sources:  # sha256 of the all_data/ recordings measured
  biwi_eth: cf8d3fd342a15f409ebc2a1fc76b91a0f06390bd21f1e11410f3859331ab082b
method: {margin: 0.4, min_width: 0.4, min_area: 0.2, simplify: 0.1, digits: 2}
extent: [-7.69, -3.17, 14.42, 13.21]  # of the tracks
clearance: 0.39  # m every track keeps from every polygon
obstacles:
  - {kind: polygon, points: [[-7.5, -3.07], [-5.98, 1.02], [-6.03, 1.37], [-7.57, 3.12]]}
  - {kind: polygon, points: [[-7.5, -3.07], [-5.23, -1.11], [-5.14, -0.65], [-5.28, -0.19], [-5.69, 0.78], [-5.98, 1.02]]}
  - {kind: polygon, points: [[-7.5, -3.07], [-5.33, -2.55], [-5.04, -2.11], [-5.04, -1.55], [-5.23, -1.11]]}
  - {kind: polygon, points: [[-7.5, -3.07], [-5.24, -3.03], [-5.33, -2.55]]}
  - {kind: polygon, points: [[-3.32, -3.06], [14.26, -3.06], [8.18, 2.14], [4.86, 1.85], [0.98, 0.76], [-1.58, -0.69], [-2.06, -1.11], [-3.37, -2.93]]}
  - {kind: polygon, points: [[14.26, -3.06], [12.24, 2.59], [11.72, 3.31], [8.18, 2.14]]}
  - {kind: polygon, points: [[14.26, -3.06], [12.96, 2.53], [12.24, 2.59]]}
  - {kind: polygon, points: [[14.26, -3.06], [13.66, 3.35], [12.96, 2.53]]}
  - {kind: polygon, points: [[14.26, -3.06], [14.31, 4.45], [13.67, 4.26], [13.66, 3.35]]}
  - {kind: polygon, points: [[-5.28, -0.19], [-4.62, 0.9], [-5.69, 0.78]]}
  - {kind: polygon, points: [[-6.03, 1.37], [-5.77, 1.7], [-7.57, 3.12]]}
  - {kind: polygon, points: [[-5.77, 1.7], [-4.13, 2.14], [-4.11, 2.32], [-5.11, 2.83], [-7.57, 3.12]]}
  - {kind: polygon, points: [[-7.13, 4.91], [-6.77, 5.44], [-6.99, 5.96], [-7.51, 4.94]]}
  - {kind: polygon, points: [[-7.51, 4.94], [-7.05, 7.23], [-7.59, 13.04]]}
  - {kind: polygon, points: [[-7.51, 4.94], [-6.99, 5.96], [-6.74, 6.69], [-7.05, 7.23]]}
  - {kind: polygon, points: [[14.26, 7.01], [14.31, 13.05], [13.57, 7.64], [13.86, 7.18]]}
  - {kind: polygon, points: [[-7.05, 7.23], [-6.91, 7.55], [-6.75, 8.42], [-7.59, 13.04]]}
  - {kind: polygon, points: [[-6.91, 7.55], [-6.5, 7.77], [-6.75, 8.42]]}
  - {kind: polygon, points: [[13.57, 7.64], [14.31, 13.05], [12.98, 8.06]]}
  - {kind: polygon, points: [[12.98, 8.06], [14.31, 13.05], [11.34, 8.92], [12.23, 8.2]]}
  - {kind: polygon, points: [[10.03, 8.27], [10.65, 8.4], [10.89, 8.83], [8.53, 9.08], [8.61, 8.57]]}
  - {kind: polygon, points: [[-6.75, 8.42], [-6.58, 8.95], [-7.59, 13.04]]}
  - {kind: polygon, points: [[10.89, 8.83], [11.34, 8.92], [14.31, 13.05], [8.19, 9.33], [8.53, 9.08]]}
  - {kind: polygon, points: [[7.39, 8.84], [7.72, 9.22], [6.49, 9.24]]}
  - {kind: polygon, points: [[-6.58, 8.95], [-5.32, 12.39], [-5.36, 13.11], [-7.59, 13.04]]}
  - {kind: polygon, points: [[-6.58, 8.95], [-3.41, 10.3], [-3.99, 11.46], [-5.32, 12.39]]}
  - {kind: polygon, points: [[4.8, 9.08], [5.61, 9.26], [14.31, 13.05], [-2.47, 13.05], [-1.8, 11.86], [-1.12, 11.24], [0.82, 10.05]]}
  - {kind: polygon, points: [[7.72, 9.22], [8.19, 9.33], [14.31, 13.05], [6.49, 9.24]]}
  - {kind: polygon, points: [[6.49, 9.24], [14.31, 13.05], [5.61, 9.26]]}
  - {kind: polygon, points: [[-3.69, 12.46], [-3.43, 12.58], [-3.68, 13.11], [-4.35, 13.11], [-4.4, 12.93]]}
