# Two Digits swap places through a crossing crowd; each sees the other as a neighbour.
version: 1
name: two_robots
seed: 0
duration: 25.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 16, center: [6.0, 0.0], size: 8.0, angle: 1.5707963}
robots:
  - id: digit_0
    start: [0.0, 0.5]
    goal: [12.0, 0.5]
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
  - id: digit_1
    start: [12.0, -0.5]
    goal: [0.0, -0.5]
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
