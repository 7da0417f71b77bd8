# The paper's UNIV experiment with the LIP backend (Fig. 5b): a UNIV pedestrian is replaced by
# the LIP model driven by the STL planner trained with UNIV held out and the MPC; its CoM path
# is compared with the pedestrian's ground truth (ade, fde in metrics.json).
version: 1
name: univ_substitution
seed: 0
duration: 30.0
crowd:
  dataset:
    scene: univ
    recording: students003
    substitute: auto
robots:
  - id: digit_0
    substitute: true
    backend: lip
    planner: {name: cvae, checkpoint: univ_stl}
