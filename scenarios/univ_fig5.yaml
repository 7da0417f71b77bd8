# The paper's Fig. 5c-d experiment on UNIV (students003): substitution with identical MPC
# and low-level parameters for every planner, the MPC's bounds relaxed beyond Digit's envelope
# (the paper's remark: with STL-trained paths the MPC need not be conservative), so whether Digit
# stays inside its envelope depends on the planner's paths:
#   crowdsim compare scenarios/univ_fig5.yaml --planner univ_stl --planner univ_nostl
# Each seed substitutes a different pedestrian (random: tracks of 8 s and 6 m that keep 0.6 m
# from everyone over their first 5.2 s). Replayed pedestrians within 2 m of Digit switch to ORCA (and back
# to their recording when it is 3 m away), so they avoid Digit instead of walking through it
# as kinematic replays do (measured: a replayed, or social-force, pedestrian walks into Digit
# at 1.2 m/s and knocks it over): falls then come from the locomotion, not from being run over.
version: 1
name: univ_fig5
seed: 0
duration: 30.0
crowd:
  dataset:
    scene: univ
    geometry: false  # the paper's experiment had no scene geometry
    recording: students003
    substitute: random
    switch_radius: 2.0
    switch_model: orca
    switch_back: true
robots:
  - id: digit_0
    substitute: true
    backend: mujoco
    planner: {name: cvae, checkpoint: univ_stl}
    mpc:
      limits: {v_sag_max: 2.0, dth_max: 0.8, u_f_max: 0.8}
