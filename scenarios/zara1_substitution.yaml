# The paper's ZARA1 experiment (Fig. 5c-d): one ZARA1 pedestrian is replaced by Digit, which
# walks from that pedestrian's start to its final position among the replayed crowd, driven by
# the STL planner trained with ZARA1 held out, the MPC, and the ALIP low level in MuJoCo.
version: 1
name: zara1_substitution
seed: 0
duration: 30.0
crowd:
  dataset:
    scene: zara1
    # pedestrian 90 walks alone (nearest neighbour >= 1.3 m) for 25.6 s at 0.74 m/s mean;
    # most ZARA1 pedestrians walk in pairs about 0.6 m apart, where Digit's 0.3 m footprint
    # touches the companion from the first step (auto picks such a pedestrian, id 40)
    substitute: 90
robots:
  - id: digit_0
    substitute: true
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
