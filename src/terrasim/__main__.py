import sys

from terrasim.cli import main

sys.exit(main())
