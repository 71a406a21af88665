"""poe-ocp command line: ``python run_ocp.py [COMMAND] [options]`` (see ``--help``)."""

import sys

if __name__ == "__main__":
    # the import stands inside the handler: Ctrl-C while it runs is exit 130, one line
    try:
        from study.cli import main

        status = main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        status = 130
    sys.exit(status)
