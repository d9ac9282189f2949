"""``python3 -m gritpy``, the same as the ``gritpy`` command of a pip install: see gritpy.cli."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
