"""The bench's navigation figure draws what run_navigation returns (the bench itself runs for
minutes and is not part of the tests: its figure code is, on one quick kinematic run)."""

from cartpush.experiments.navigation_bench import _plot_scenario
from cartpush.navigation.maps import load_map
from cartpush.navigation.navigate import global_path, run_navigation
from cartpush.navigation.scenarios import SCENARIOS


def test_the_scenario_figure_is_drawn_from_a_navigation_run(tmp_path):
    scenario = SCENARIOS["narrow_u_turn"]
    occupancy = load_map(scenario.map_path)
    path = global_path(occupancy, scenario.start, scenario.goal)
    m, run, _, peds = run_navigation(occupancy, scenario.start, scenario.goal, path=path)  # the kinematic simulator
    name = _plot_scenario(tmp_path, scenario, occupancy, path, {"lf-mpc+gob": (run, m, peds)})
    assert name == "navigation_narrow_u_turn.png" and (tmp_path / name).stat().st_size > 20_000
