"""``python -m timescale`` and the ``timescale`` console script."""

import sys

from timescale.cli import main

if __name__ == "__main__":
    sys.exit(main())
