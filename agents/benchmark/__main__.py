"""``python -m agents.benchmark``: :func:`agents.benchmark.driver.main`."""

import sys

from agents.benchmark.driver import main

if __name__ == "__main__":
    sys.exit(main())
