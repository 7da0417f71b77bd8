# A circle swap: 12 ORCA pedestrians on a 10 m circle walk to their antipodes while Digit
# crosses the circle's diameter.
version: 1
name: circle_swap
seed: 0
duration: 30.0
crowd:
  reactive:
    model: orca
    flows:
      - {kind: circle, count: 12, center: [0.0, 0.0], size: 10.0}
robots:
  - id: digit_0
    start: [-6.0, 0.5]
    goal: [6.0, 0.5]
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
