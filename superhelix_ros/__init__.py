"""superhelix_ros: superhelical flagellum swimmer (SBT/RFT) for ROS 2.

Layers: ``superhelix_ros.model`` (pure numerics) → engine → ``msg_adapters`` → node/CLI.
Importing this package imports nothing heavy.
"""

__version__ = "0.1.0"
