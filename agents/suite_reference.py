"""``python -m agents.suite_reference``: an alias of :mod:`agents.benchmark.suite_reference`'s CLI."""

import sys

from agents.benchmark.suite_reference import main

if __name__ == "__main__":
    sys.exit(main())
