"""Train an SB3 agent on gear_env: a thin shim over ``agents.learning.training.main``.

python train.py --algo ppo --env gear_env/HelicalGear-v0 --out runs/ppo
"""

import sys

from agents.learning.training import main

if __name__ == "__main__":
    sys.exit(main())
