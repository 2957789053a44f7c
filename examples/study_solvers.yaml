# cartpush sweep examples/study_solvers.yaml --out /tmp/solvers
#
# LF-MPC + GOB with FATROP's converged solves against the real-time iteration (one checked
# Gauss-Newton step a tick, docs/design.md), on every route the tests drive: the shipped
# scenarios (the crowded hall over five walker seeds) and public maps nobody here drew
# (navigation2's depot, AWS RoboMaker's small warehouse), in the kinematic simulator and on
# the MuJoCo robot. 12 routes x 2 solvers x 2 simulations = 48 runs.
command: navigate
grid:
  solver: [fatrop, rti]
  simulation: [kinematic, mujoco]
cases:
  - {map: ../cartpush/scenarios/long_route.yaml, start: [2.2, 1.4, 0.0], goal: [2.15, 10.0, 1.5708]}
  - {map: ../cartpush/scenarios/narrow_u_turn.yaml, start: [2.2, 1.2, 0.0], goal: [2.5, 4.0, 3.14159]}
  - {map: ../cartpush/scenarios/tight_u_turn.yaml, start: [2.2, 1.0, 0.0], goal: [2.5, 2.6, 3.14159]}
  - {map: ../cartpush/scenarios/crowded_hall.yaml, start: [2.2, 4.0, 0.0], goal: [12.5, 3.0, 0.0], pedestrians: 6, seed: 0}
  - {map: ../cartpush/scenarios/crowded_hall.yaml, start: [2.2, 4.0, 0.0], goal: [12.5, 3.0, 0.0], pedestrians: 6, seed: 1}
  - {map: ../cartpush/scenarios/crowded_hall.yaml, start: [2.2, 4.0, 0.0], goal: [12.5, 3.0, 0.0], pedestrians: 6, seed: 2}
  - {map: ../cartpush/scenarios/crowded_hall.yaml, start: [2.2, 4.0, 0.0], goal: [12.5, 3.0, 0.0], pedestrians: 6, seed: 3}
  - {map: ../cartpush/scenarios/crowded_hall.yaml, start: [2.2, 4.0, 0.0], goal: [12.5, 3.0, 0.0], pedestrians: 6, seed: 4}
  - {map: ../tests/data/nav2_maps/depot.yaml, start: [3.5, 7.5, 0], goal: [10.0, 9.0, 3.14159]}
  - {map: ../tests/data/nav2_maps/depot.yaml, start: [3.5, 7.5, 0], goal: [12.0, 2.5, -1.5708]}
  - {map: ../tests/data/aws_small_warehouse/map.yaml, start: [1.0, -8.0, 1.5708], goal: [-4.0, -2.0, -1.5708]}
  - {map: ../tests/data/aws_small_warehouse/map.yaml, start: [1.0, -8.0, 1.5708], goal: [1.0, -8.0, -1.5708]}
