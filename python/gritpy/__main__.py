"""``python3 -m gritpy``: see gritpy.cli."""

import sys

from .cli import main

sys.exit(main())
