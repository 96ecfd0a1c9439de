"""Crazyflie 2.1 rigid-body simulator (pure physics core; the ROS node lives beside it)."""
