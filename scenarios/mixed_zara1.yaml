# Mixed replay + reactive: the ZARA1 crowd is replayed, but a replayed pedestrian who comes
# within 2 m of Digit switches to the social force toward its recorded goal (so the replayed
# crowd reacts to the robot) and switches back to its recording once Digit is 3 m away.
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
    switch_back: true
robots:
  - id: digit_0
    substitute: true
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
