"""Planning: reduced-order models, the MPC planners with CBF collision avoidance, the
kinematic simulator and the reference tasks of the paper's motion-planning experiment."""
