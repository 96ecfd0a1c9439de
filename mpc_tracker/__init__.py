"""CasADi QP MPC tracker for the Crazyflie (pure math core; the ROS node lives beside it)."""
