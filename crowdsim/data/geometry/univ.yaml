# Static obstacles of the ETH/UCY scene univ: convex polygons in world
# metres where no recorded track ever enters (a measurement of the tracks, not a copy).
# Regenerate: CROWDSIM_DATA=DIR python -m crowdsim.data.measure_geometry univ
version: 1
scene: univ
sources:  # sha256 of the all_data/ recordings measured
  students001: a6d87f278d94136fe39b8be91555487a29ac77259ae403b9dba2d5c18caf7b5b
  students003: e25798b660634330aa89f8bb259425de720e84d0873902726c1d1f4ccff21d6c
method: {margin: 0.4, min_width: 0.4, min_area: 0.2, simplify: 0.1, digits: 2}
extent: [-0.46, -0.32, 15.47, 13.89]  # of the tracks
clearance: 0.39  # m every track keeps from every polygon
obstacles:
  - {kind: polygon, points: [[-0.19, 8.97], [0.1, 9.15], [0.06, 10.3], [0.04, 10.64], [-0.32, 12.31], [-0.36, 9.04]]}
  - {kind: polygon, points: [[0.1, 9.15], [0.85, 9.2], [0.33, 10.04], [0.06, 10.3]]}
  - {kind: polygon, points: [[0.85, 9.2], [1.77, 9.92], [0.76, 10.06], [0.33, 10.04]]}
  - {kind: polygon, points: [[1.77, 9.92], [2.45, 10.16], [2.47, 11.03], [2.29, 11.13], [1.88, 10.98], [0.76, 10.06]]}
  - {kind: polygon, points: [[0.04, 10.64], [0.83, 11.61], [0.42, 12.12], [-0.32, 12.31]]}
  - {kind: polygon, points: [[4.73, 12.84], [5.48, 12.9], [5.71, 13.22], [4.07, 13.79], [3.97, 13.69], [4.32, 13.03]]}
  - {kind: polygon, points: [[5.71, 13.22], [6.1, 13.35], [6.17, 13.69], [4.07, 13.79]]}
