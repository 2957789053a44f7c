# cartpush sweep examples/study_frameworks.yaml --out /tmp/study
#
# The paper's three navigation frameworks on public maps nobody here drew: navigation2's depot
# (a heading reversal between the pillars, round the middle pillar) and AWS RoboMaker's small
# warehouse (round a rack into the west bay, and turning round where the cart stands), on the
# MuJoCo robot with and without the paper's heavy payload. 3 x 2 x 4 = 24 runs, each a
# `cartpush navigate` of its own (docs/studies.md).
command: navigate
fixed:
  simulation: mujoco
grid:
  framework:
    lf-mpc+gob: {planner: lf-mpc, controller: gob}
    nmpc+pd: {planner: nmpc, controller: pd}
    wb-mpc+pd: {planner: wb-mpc, controller: pd}
  payload: [0, 22.2]
cases:
  - {map: ../tests/data/nav2_maps/depot.yaml, start: [3.5, 7.5, 0], goal: [10.0, 9.0, 3.14159]}
  - {map: ../tests/data/nav2_maps/depot.yaml, start: [3.5, 7.5, 0], goal: [12.0, 2.5, -1.5708]}
  - {map: ../tests/data/aws_small_warehouse/map.yaml, start: [1.0, -8.0, 1.5708], goal: [-4.0, -2.0, -1.5708]}
  - {map: ../tests/data/aws_small_warehouse/map.yaml, start: [1.0, -8.0, 1.5708], goal: [1.0, -8.0, -1.5708]}
