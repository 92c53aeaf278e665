"""``python -m hw dry-run ...``: the ``hw`` commands without the main CLI."""

import sys

from hw.cli import main

if __name__ == "__main__":
    sys.exit(main())
