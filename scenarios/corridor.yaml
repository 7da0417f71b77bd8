# A bidirectional corridor 20 m x 4 m between two walls: two opposing ORCA streams, Digit walks
# along it with one of them.
version: 1
name: corridor
seed: 0
duration: 30.0
crowd:
  reactive:
    model: orca
    flows:
      - {kind: corridor, count: 24, center: [10.0, 0.0], size: 20.0, width: 3.4, angle: 0.0}
obstacles:
  - {kind: wall, points: [[-2.0, -2.0], [22.0, -2.0]]}
  - {kind: wall, points: [[-2.0, 2.0], [22.0, 2.0]]}
robots:
  - id: digit_0
    start: [0.0, 0.0]
    goal: [18.0, 0.0]
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
