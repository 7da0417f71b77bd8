"""Social path planners: observation -> 8-waypoint path relative to the robot."""
