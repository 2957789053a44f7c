"""Starting the on-robot runtime.

    python examples/robot_run.py --config examples/robot.toml            # on the robot (can0 up)
    python examples/robot_run.py --config examples/robot.toml --simulate # anywhere: the MuJoCo robot

The runtime runs the arm controller at control_hz and the motor bus at can_hz on its own
thread; this script plays the planner, sending a plan every 50 ms (here: hold the centred
push pose and creep forward). Stop sending plans and the runtime stops the robot safely.
"""

from __future__ import annotations

import argparse
import sys
import time

from cartpush.hardware import ArmMotors, ConfigError, MotorFaultError, load_config, make_runtime, open_bus
from cartpush.robot import CENTRED_PSI, load_robot


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", required=True)
    parser.add_argument("--simulate", action="store_true",
                        help="simulated MIT motors on a socketpair, whose joints are the MuJoCo robot's "
                             "arms gripping the cart's handle (hardware in the loop)")
    parser.add_argument("--seconds", type=float, default=5.0)
    parser.add_argument("--simulate-fault", type=float, metavar="SECONDS",
                        help="with --simulate: the left elbow reports error code 5 this long into the run "
                             "(a rehearsal of the fault path)")
    args = parser.parse_args()
    if args.simulate_fault is not None and not args.simulate:
        parser.error("--simulate-fault needs --simulate")
    try:
        config = load_config(args.config)
        world, sim, base = None, None, None  # base: the runtime's, once made (the world follows it)
        if args.simulate:
            # The arms' motors must close the chain through the cart's handle, as on the robot:
            # free motor inertias leave the grasp width to drift (0.4 m to 1.3 m in 10 s) until
            # a joint overspeeds, 13-26 s into every run.
            from cartpush.sim.hil import simulated_arms

            world, sim = simulated_arms(config, lambda: base.last_command)
            bus = sim.bus
        else:
            bus, _ = open_bus(config)
    except (ConfigError, ValueError) as err:
        print(f"robot_run: error: {err}", file=sys.stderr)
        return 2
    motors = ArmMotors(bus, config, simulated=sim)
    motors.configure()
    try:
        motors.activate(0.0)
        runtime, base = make_runtime(config, motors)
        if world is not None:
            world.start()
        runtime.start()
        t0 = time.monotonic()
        while time.monotonic() < t0 + args.seconds:
            runtime.set_plan(CENTRED_PSI[:3], CENTRED_PSI[3], 0.05, 0.0)
            time.sleep(0.05)
            if args.simulate_fault is not None and time.monotonic() >= t0 + args.simulate_fault:
                sim.inject(1, "error_code", error_code=5)
        runtime.stop()
        if world is not None:  # what the simulated robot did: pushed the cart, held the grasp
            cart, _ = world.truth()
            grasp = load_robot().q_to_psi(runtime.joint_state[0])[3]
            print(f"simulated: the cart moved {cart[0]:.3f} m, grasp width {grasp:.3f} m")
        print(runtime.stats)
        motors.raise_on_fault()  # a fault the bus thread latched while the runtime ran
    except MotorFaultError as err:
        print(f"robot_run: motor fault on {err.motor} (code {err.code}): {err}", file=sys.stderr)
        return 1
    finally:
        motors.deactivate()
        if world is not None:
            world.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
