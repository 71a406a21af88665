"""poe-ocp command line: ``python run_ocp.py [COMMAND] [options]`` (see ``--help``)."""

import sys

from study.cli import main

if __name__ == "__main__":
    sys.exit(main())
