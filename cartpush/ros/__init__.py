"""cartpush on ROS 2 (the ``ros`` extra): ``cartpush ros``, the node that runs the whole stack
on a robot, and ``cartpush ros-sim``, the MuJoCo robot and cart as a separate process on the
same topics, its arm motors answering MIT frames on a Unix socket."""
