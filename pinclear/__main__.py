"""``python -m pinclear`` is the ``pinclear`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
