# A synthetic crossing flow: 30 social-force pedestrians walk north-south across Digit's
# 14 m path east.
version: 1
name: crossing
seed: 0
duration: 25.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 30, center: [7.0, 0.0], size: 10.0, angle: 1.5707963}
robots:
  - id: digit_0
    start: [0.0, 0.0]
    goal: [14.0, 0.0]
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
