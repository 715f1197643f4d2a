"""``python -m superhelix_ros`` runs the ``superhelix`` command line."""

from superhelix_ros.ros.launch import superhelix

if __name__ == "__main__":
    raise SystemExit(superhelix())
