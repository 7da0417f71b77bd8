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
    # auto: the longest track through the densest part, never within 0.6 m of anyone (most
    # ZARA1 pedestrians walk in pairs, where Digit's footprint would touch the companion);
    # in crowds_zara01 that is pedestrian 56, 15.5 m in 13.6 s
    substitute: auto
robots:
  - id: digit_0
    substitute: true
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
