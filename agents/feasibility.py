"""``python -m agents.feasibility``: an alias of :mod:`agents.benchmark.feasibility`'s CLI."""

import sys

from agents.benchmark.feasibility import main

if __name__ == "__main__":
    sys.exit(main())
