import sys

from .app.cli import main

if __name__ == "__main__":  # not when a spawned process (the robot's loop) imports it as its parent's main
    sys.exit(main())
