"""The robots a navigation run can drive, by name: what the command line picks.

- ``kinematic``: the kinematic simulator (the planner's commands executed exactly; it sees
  the map, having no scanner);
- ``mujoco``: the MuJoCo robot pushing the cart, its arm controller at 3 kHz, a simulated
  2-D LiDAR seeing the map's walls and any unmapped obstacles placed in the world;
- ``hil`` (a robot configuration given): the same MuJoCo world, its arms behind simulated MIT
  motors on a socket of can_frames, driven by the C++ motor group and runtime in real time.
"""

from __future__ import annotations

from cartpush.choices import SIMULATIONS  # noqa: F401 (the command line's names, named here too)
from cartpush.navigation.maps import OccupancyMap
from cartpush.planning.kinematic_sim import KinematicFactory
from cartpush.sim.lidar import LidarConfig
from cartpush.sim.push_plant import PlantFactory
from cartpush.sim.world import wall_boxes


def robot_factory(simulation: str, occupancy: OccupancyMap, controller: str = "gob", payload_kg: float = 0.0,
                  world_obstacles=(), lidar: LidarConfig = LidarConfig(), robot_config=None):
    """The factory run_navigation takes (cart pose -> robot). With `robot_config` (a
    cartpush.hardware.RobotConfig) the MuJoCo robot runs behind the real driver path; its
    controller is the configuration's."""
    if robot_config is not None:
        if simulation != "mujoco":
            raise ValueError("a robot configuration runs on the MuJoCo robot (hardware in the loop)")
        from cartpush.sim.hil import HilFactory

        return HilFactory(robot_config, wall_boxes(occupancy) + tuple(world_obstacles), lidar, payload_kg)
    if simulation == "kinematic":
        if world_obstacles:
            raise ValueError("--world-obstacles needs a robot that sees them: use --simulation mujoco")
        return KinematicFactory()
    if simulation == "mujoco":
        return PlantFactory(controller=controller, payload_kg=payload_kg,
                            world=wall_boxes(occupancy) + tuple(world_obstacles), lidar=lidar)
    raise ValueError(f"unknown simulation '{simulation}' (choose from {', '.join(SIMULATIONS)})")
