"""The names the command line offers (simulations, planners, solvers, the paper's references),
importable without the packages that implement them: the parser is built on every call, and
bad input is refused before MuJoCo, CasADi or SciPy load (about a second). Each is the keys
of its implementation's own table; a test checks that they agree."""

SIMULATIONS = ("mujoco", "kinematic")  # sim.robots.robot_factory
PLANNER_NAMES = ("nmpc", "wb-mpc", "tt-mpc", "lf-mpc")  # planning.mpc.PLANNERS
SOLVER_NAMES = ("fatrop", "ipopt", "rti")  # planning.solvers.make_solver
DEFAULT_SOLVER = "rti"
PAPER_SOLVER = "ipopt"
REFERENCE_NAMES = ("trapezoidal_wave", "sharp_sine", "square_wave", "noisy_zigzag", "u_turn_pose")  # planning.references.GENERATORS
