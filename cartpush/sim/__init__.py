"""Dynamic simulation of robot, cart and payload (MuJoCo), built from the URDFs."""
