"""Train a learned agent on gear_env: a thin shim over ``agents.teaching.main``.

``agents.learning.training.main`` (the CLI) training through ``agents.teaching.train_agent``.

python train.py --algo ppo --env gear_env/HelicalGear-v0 --out runs/ppo
"""

import sys

from agents.teaching import main

if __name__ == "__main__":
    sys.exit(main())
