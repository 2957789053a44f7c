"""The bench's navigation figure draws what run_navigation returns (the bench itself runs for
minutes and is not part of the tests: its figure code is, on one quick kinematic run)."""

import pytest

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


@pytest.mark.slow
def test_the_corridor_sweep_reports_the_narrowest_width_and_draws_it(tmp_path):
    """On the kinematic simulator, two widths: at 3.6 m (too narrow for the truck-trailer
    search) the maneuver with the arms turns round and the run passes; 2.0 m has no global
    path, from either planner, and no run."""
    from cartpush.experiments.bench import _markdown_table
    from cartpush.experiments.corridor_sweep import corridor_sweep, plot_corridor_sweep
    from cartpush.experiments.navigation_bench import FRAMEWORK_COLOURS

    sweep = corridor_sweep(widths=(2.0, 3.6), simulation="kinematic", frameworks=["lf-mpc+gob"])
    assert [(r["width_m"], r["global_path"], r["ok"]) for r in sweep["rows"]] == [(3.6, True, True), (2.0, False, False)]
    assert sweep["rows"][1]["why"].startswith("no path: every reachable state was searched; no maneuver")
    assert sweep["narrowest"] == {"lf-mpc+gob": 3.6}
    png = plot_corridor_sweep(sweep, tmp_path / "corridor_sweep.png", FRAMEWORK_COLOURS, "kinematic")
    assert png.stat().st_size > 20_000
    assert "| 2 | lf-mpc+gob | no |" in _markdown_table(sweep["rows"], ["width_m", "framework", "global_path"])
