"""Conversions between the numpy state of the swimmer and ROS 2 messages.

Uses only the message packages (never rclpy), so conversions test without a ROS graph. The
node, recorder and replay build on it; the physics core (``superhelix_ros.model``) knows nothing
of ROS.
"""
