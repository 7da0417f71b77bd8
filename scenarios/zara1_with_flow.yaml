# A replay plus a flow: the ZARA1 substitution (auto: pedestrian 56) with a 10-person
# social-force crossing flow beside the recorded crowd, its 12 m square moved into the plaza
# (offset) and without its walls, so that its people stream west-east and south-north across
# ZARA1 among the replayed ones (they avoid them and the robot, and leave at their goals).
version: 1
name: zara1_with_flow
seed: 0
duration: 30.0
crowd:
  dataset:
    scene: zara1
    geometry: false  # its crossing flow's northbound stream starts inside ZARA1's obstacles
    substitute: auto
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 10, offset: [1.5, 0.0], walls: false}
robots:
  - id: digit_0
    substitute: true
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
