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
    # auto: the longest track through the densest part, never within 0.6 m of anyone (most
    # ZARA1 pedestrians walk in pairs, where Digit's footprint would touch the companion);
    # in crowds_zara01 that is pedestrian 56, 15.5 m in 13.6 s
    substitute: auto
robots:
  - id: digit_0
    substitute: true
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
    mpc:
      limits: {v_sag_max: 2.0, dth_max: 0.8, u_f_max: 0.8}
