"""``python -m agents.feasibility_twostage``: an alias of its benchmark module's CLI.

The module is :mod:`agents.benchmark.feasibility_twostage`.
"""

import sys

from agents.benchmark.feasibility_twostage import main

if __name__ == "__main__":
    sys.exit(main())
