# Mixed replay + reactive: the ZARA1 crowd is replayed, but a replayed pedestrian who comes
# within 2 m of Digit switches to the social force (and reacts to the robot), and a crossing
# flow of 10 social-force pedestrians (without its walls) is added to the scene.
version: 1
name: mixed_zara1
seed: 0
duration: 30.0
crowd:
  dataset:
    scene: zara1
    substitute: auto
    switch_radius: 2.0
    switch_model: social_force
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 10, offset: [1.0, 0.0], walls: false}
robots:
  - id: digit_0
    substitute: true
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
