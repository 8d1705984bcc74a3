"""PPO training with stable-baselines3 and policy evaluation reports for BladeCut-v0.

``python -m training.train --config training/configs/quick.yaml`` trains (docs/training.md);
``python -m training.evaluate --run out/runs/quick`` writes the evaluation report.

Importing the package makes the numerical libraries single-threaded unless the caller chose
otherwise: on a small CPU machine one process per environment (and one for PPO) is the fastest
layout, and the worker processes inherit these settings.
"""

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
