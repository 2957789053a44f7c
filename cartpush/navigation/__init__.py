"""Navigation: ROS map_server maps, the inflated costmap (the global planner and the
navigation loop build on these)."""
