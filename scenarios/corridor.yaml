# A bidirectional corridor (4 m wide, walled): two opposing ORCA streams of 15 each; Digit
# walks the corridor's length against one of them.
version: 1
name: corridor
seed: 0
duration: 40.0
crowd:
  reactive:
    model: orca
    flows:
      - {kind: corridor, count: 30}
robots:
  - id: digit_0
    backend: lip
    planner: {name: cvae, checkpoint: zara1_stl}
