# ZARA1 with its measured static obstacles (crowdsim/data/geometry/zara1.yaml: the places no
# recorded track enters, docs/scenarios.md "Scene geometry"): Digit walks from the west end of
# the walkway to the gap in the northern obstacles at x = 12-14 m that the recorded people use,
# so its route turns round the obstacles' corner. The replayed pedestrians switch to the
# social force within 2 m of Digit (and back at 3 m); as reactive people they collide with the
# obstacles (Pymunk static bodies), and Digit's MPC keeps its barrier rows off their edges.
#   crowdsim run scenarios/zara1_geometry.yaml --backend lip
version: 1
name: zara1_geometry
seed: 0
duration: 45.0
crowd:
  dataset:
    scene: zara1
    geometry: true  # the default for the five held-out scenes; false: no obstacles
    switch_radius: 2.0
    switch_model: social_force
    switch_back: true
robots:
  - id: digit_0
    start: [3.0, 5.0]
    goal: [12.9, 11.0]
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
