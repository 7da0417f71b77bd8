# A circle swap: 24 ORCA pedestrians on a circle walk to their antipodes while Digit crosses
# the circle through its centre, where they all meet.
version: 1
name: circle_swap
seed: 0
duration: 30.0
crowd:
  reactive:
    model: orca
    flows:
      - {kind: circle, count: 24}
robots:
  - id: digit_0
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
