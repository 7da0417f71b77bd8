# A synthetic crossing: two perpendicular social-force streams of 40 pedestrians in a walled
# square; Digit crosses it diagonally, through both streams.
version: 1
name: crossing
seed: 0
duration: 30.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 40}
robots:
  - id: digit_0
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
