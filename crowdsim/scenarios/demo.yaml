# The built-in demo of `crowdsim run` (no dataset needed): a synthetic crowd crossing Digit's
# path; the shipped STL planner; the MPC; Digit in MuJoCo.
version: 1
name: demo
description: >-
  Digit crosses a 12 m walled square diagonally while two perpendicular social-force streams
  of 16 pedestrians cross its path.
seed: 0
# 12.7 m to the goal at a mean speed of at most 0.6 m/s (Digit's measured envelope); the
# planner slows down over the last metre: Digit arrives after about 25 s
duration: 40.0
crowd:
  reactive:
    model: social_force
    flows:
      - {kind: crossing, count: 16}
robots:
  - id: digit_0
    backend: mujoco
    # The box-trained STL weights: the region weights (zara1_stl since 128b8ce) succeed on 12 of
    # 18 demo seeds against 18 of 18 for these on 4776f22 with c942700's MPC (13 of 18 on main
    # c942700, after 50de324 changed Digit's velocity; docs/scenarios.md, issue 14 sixth round)
    planner: {name: cvae, checkpoint: zara1_stl_box}
