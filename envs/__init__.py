"""Stage II cutting model (finite elements) and the BladeCut-v0 Gymnasium environment.

Importing the package registers ``BladeCut-v0`` with Gymnasium (Gymnasium 1.x loads no
entry-point plugins), so ``import envs; gymnasium.make("BladeCut-v0")`` and, with no import,
``gymnasium.make("envs:BladeCut-v0")`` both work; constructor keyword arguments pass through
(``gymnasium.make("BladeCut-v0", fidelity="fast")``, see envs/bladecut_v0.py).
"""

import gymnasium

#: episode length of the registration: 1000 steps = 10 s at the default 10 ms control period
MAX_EPISODE_STEPS = 1000

if "BladeCut-v0" not in gymnasium.registry:
    gymnasium.register(id="BladeCut-v0", entry_point="envs.bladecut_v0:BladeCutEnv",
                       max_episode_steps=MAX_EPISODE_STEPS)
