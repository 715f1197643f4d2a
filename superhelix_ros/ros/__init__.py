"""The ROS 2 layer: the swimmer node (wiring only), the bag recorder and player, the process
life cycle and the QoS profiles. Everything below (``model``, ``runtime``, ``bag``,
``msg_adapters``) imports no rclpy."""
