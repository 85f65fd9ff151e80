import sys

from terrasim.cli import main

if __name__ == "__main__":  # (docs tools import every module: running the CLI is for python -m terrasim)
    sys.exit(main())
