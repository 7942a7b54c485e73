"""The tracker emulator: plant, overhead camera, odometry and EKF (pure) + a thin Zenoh node."""
