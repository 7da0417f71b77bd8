# The paper's Fig. 5c-d experiment: the ZARA1 substitution with identical MPC and low-level
# parameters for every planner, the MPC's bounds relaxed beyond Digit's envelope (the paper's
# remark: with STL-trained paths the MPC need not be conservative). Whether Digit stays inside
# its envelope then depends on the planner's paths:
#   crowdsim compare scenarios/zara1_fig5.yaml --planner zara1_stl --planner zara1_nostl
version: 1
name: zara1_fig5
seed: 0
duration: 20.0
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
    mpc:
      limits: {v_sag_max: 2.0, dth_max: 0.8, u_f_max: 0.8}
