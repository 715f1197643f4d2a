"""``python -m superhelix_ros`` runs the ``superhelix`` command line."""

from superhelix_ros.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
