"""``python -m lattice_control``: the ``lattice-control`` command line."""

import sys

from .cli import main

if __name__ == '__main__':
    sys.exit(main())
