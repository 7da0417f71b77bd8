# Two Digits in one crowd: both cross the walled square of a 20-person crossing flow, side by
# side (the flow's robot starts); each sees the other as a neighbour, and the pedestrians see
# both.
version: 1
name: two_robots
seed: 0
duration: 30.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 20}
robots:
  - id: digit_0
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
  - id: digit_1
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
