"""``cartpush tune``: Optuna over a controller's declared ranges, the study in a real
database that a second call continues, a best.json that ``control --params`` and the robot
configuration's ``[controller]`` accept."""

import json
import sqlite3
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from cartpush import _core
from cartpush.control import CONTROLLER_NAMES, load_params, make_controller

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "robot.toml"


def _tune(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "cartpush", "tune", *map(str, args)], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(), timeout=timeout)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_every_controller_declares_ranges_around_its_defaults(name):
    c = make_controller(name)
    assert c.tunable, name
    for param, (lo, hi) in c.tunable.items():
        assert param in c.parameters and 0 < lo < c.parameters[param] < hi, (param, lo, hi)
        make_controller(name, **{param: lo})  # both ends are parameters the controller takes
        make_controller(name, **{param: hi})


@pytest.mark.slow
def test_a_study_continues_and_its_best_drives_the_control_experiment(tmp_path, cli):
    out = tmp_path / "study"
    res = _tune("--controller", "pd", "--payloads", "0", "--task", "step", "--trials", "2", "--out", out,
                "--workers", "2")
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("tune pd: 2 trials (2 now), best mean theta1 RMSE "), res.stdout
    best = json.loads((out / "best.json").read_text())
    assert best["controller"] == "pd" and best["trials"] == 2 and set(best["params"]) == {"kp", "kd"}
    defaults = make_controller("pd").parameters
    with sqlite3.connect(out / "study.db") as db:  # a real database: trial 0 holds the defaults
        rows = db.execute("SELECT t.number, p.param_name, p.param_value FROM trials t JOIN trial_params p "
                          "ON t.trial_id = p.trial_id ORDER BY t.number").fetchall()
    assert {name: v for n, name, v in rows if n == 0} == pytest.approx({"kp": defaults["kp"], "kd": defaults["kd"]})
    assert best["defaults_value_rad"] is not None and best["value_rad"] <= best["defaults_value_rad"]
    assert (out / "history.png").stat().st_size > 0
    # a second call continues the same study
    res = _tune("--controller", "pd", "--payloads", "0", "--task", "step", "--trials", "1", "--out", out)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("tune pd: 3 trials (1 now)"), res.stdout
    assert json.loads((out / "best.json").read_text())["trials"] == 3
    assert (out / "importances.png").stat().st_size > 0
    # another question in the same study is refused, naming what the study is
    res = _tune("--controller", "pd", "--payloads", "0,5.1", "--task", "step", "--trials", "1", "--out", out)
    assert res.returncode == 2 and res.stderr.count("\n") == 1
    assert "tunes pd on payloads [0.0] (tasks ['step']): give another --out or --storage" in res.stderr
    # control --params takes best.json: the tuned parameters are the ones it ran with
    best = json.loads((out / "best.json").read_text())
    r = cli("control", "--controller", "pd", "--task", "step", "--params", out / "best.json", "--out", tmp_path / "c")
    assert r.returncode in (0, 1), r.stderr
    m = json.loads((tmp_path / "c" / "metrics.json").read_text())
    assert m["params"] == pytest.approx(best["params"])
    assert m["rmse_rad"] == pytest.approx(best["rmse_by_run"]["step@0kg"], rel=1e-9)


def test_parameter_files_are_checked_where_they_enter(tmp_path):
    f = tmp_path / "p.json"
    f.write_text(json.dumps({"kp": 10.0, "speed": 2}))
    with pytest.raises(ValueError) as err:
        load_params(f, "pd")
    assert str(err.value) == f"{f}: pd has no parameter 'speed' (it has eta, kp, kd)"
    f.write_text(json.dumps({"controller": "gob", "params": {"l1": 10.0}}))
    with pytest.raises(ValueError) as err:
        load_params(f, "pd")
    assert str(err.value) == f"{f}: parameters of 'gob', not of 'pd'"
    f.write_text(json.dumps({"kp": -1.0}))
    with pytest.raises(ValueError) as err:
        load_params(f, "pd")
    assert str(err.value) == f"{f}: pd parameter kp must be positive"
    f.write_text(json.dumps({"kp": True}))
    with pytest.raises(ValueError) as err:
        load_params(f, "pd")
    assert str(err.value) == f"{f}: kp must be a finite number, got True"
    f.write_text("{")
    with pytest.raises(ValueError, match=r": not valid JSON: "):
        load_params(f, "pd")
    f.write_text(json.dumps({"controller": "pd", "params": {"kp": 30.0}, "value_rad": 0.1}))
    assert load_params(f, "pd") == {"kp": 30.0}


def test_control_and_tune_refuse_bad_input_in_one_line(tmp_path, cli):
    res = cli("control", "--controller", "pd", "--params", tmp_path / "none.json", "--out", tmp_path / "o")
    assert (res.returncode, res.stderr) == (2, f"cartpush control: error: controller parameters not found: "
                                               f"{tmp_path / 'none.json'}\n")
    for args, message in ((["--payloads", "0,heavy"], "--payloads must be KG,KG,... (numbers), got '0,heavy'"),
                          (["--payloads", "0,200"], "--payloads must be between 0 and 100 kg, got 200.0"),
                          (["--payloads", "5,5"], "--payloads names a payload twice: '5,5'"),
                          (["--payloads", "0", "--storage", "study.db"],
                           "--storage must be a database URL (sqlite:///FILE, postgresql://...), got 'study.db'")):
        res = cli("tune", "--controller", "pd", "--trials", "1", "--out", tmp_path / "o", *args)
        assert (res.returncode, res.stderr) == (2, f"cartpush tune: error: {message}\n"), res.stderr
    res = cli("tune", "--controller", "pd", "--payloads", "0", "--trials", "0", "--out", tmp_path / "o")
    assert res.stderr == "cartpush tune: error: --trials must be between 1 and 100000, got 0\n"
    assert not (tmp_path / "o").exists()


def test_the_robot_configuration_takes_the_tuned_parameters(tmp_path):
    from cartpush.hardware import ConfigError, load_config
    from cartpush.robot import load_robot

    best = tmp_path / "best.json"
    best.write_text(json.dumps({"controller": "gob", "params": {"l1": 20.0, "kp_joint": 3.0}}))
    robot = tmp_path / "robot.toml"
    robot.write_text(EXAMPLE.read_text().replace('[controller]\nname = "gob"',
                                                 '[controller]\nname = "gob"\nparams = "best.json"'))
    assert load_config(robot).controller_params == {"l1": 20.0, "kp_joint": 3.0}
    # the runtime's controller is built with them: a bad one is refused by the controller itself
    config = load_config(EXAMPLE)
    sim = _core.SimulatedMotors(config.group_config())
    group = _core.MotorGroup(sim.bus, config.group_config())
    with pytest.raises(ValueError) as err:
        _core.Runtime(load_robot(), group, _core.SimulatedBase(), "gob", config.runtime, {"l1": -1.0})
    assert str(err.value) == "gob parameter l1 must be positive"
    _core.Runtime(load_robot(), group, _core.SimulatedBase(), "gob", config.runtime, {"l1": 20.0})
    best.write_text(json.dumps({"controller": "pd", "params": {"kp": 20.0}}))
    with pytest.raises(ConfigError) as err:
        load_config(robot)
    assert str(err.value) == f"{robot}: [controller] params: {best}: parameters of 'pd', not of 'gob'"
    np.testing.assert_equal(load_config(EXAMPLE).controller_params, {})
