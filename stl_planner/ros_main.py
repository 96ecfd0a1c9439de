"""The `main()` every node of the package shares: init, spin, shut down cleanly."""
from __future__ import annotations

import sys

import rclpy
from rclpy.executors import ExternalShutdownException


def run_node(node_class, args=None) -> None:
    """Spin one node until Ctrl-C or shutdown; a bad configuration is one line on stderr."""
    rclpy.init(args=args)
    try:
        node = node_class()
    except ValueError as err:           # MissionError and other configuration errors
        print(f"{node_class.__name__}: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        raise SystemExit(2) from None
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
