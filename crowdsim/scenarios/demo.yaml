# The built-in demo of `crowdsim run` (no dataset needed): a synthetic crowd crossing Digit's
# path; the shipped STL planner; MPC; Digit in MuJoCo.
version: 1
name: demo
description: Digit walks 12 m east while a seeded crowd of 16 crosses its path north-south.
seed: 0
duration: 16.0
crowd:
  reactive:
    model: social_force
    flows:
      - kind: crossing
        count: 16
        center: [6.0, 0.0]
        size: 8.0
        angle: 1.5707963
robots:
  - id: digit_0
    start: [0.0, 0.0]
    goal: [12.0, 0.0]
    backend: mujoco
    planner: {name: cvae, checkpoint: zara1_stl}
