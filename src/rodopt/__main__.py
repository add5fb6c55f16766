"""``python -m rodopt``: the same as the ``rodopt`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
