"""The world: pymunk physics, battery, charger and radio medium (range, bearing, MTU, faults).

It knows bodies, batteries and frames, never the firmware's states or the pattern: it imports neither the firmware nor
the shell (tests/test_layers.py). What a run achieved is measured outside, in :mod:`deploy.experiment`. The world's
step, the battery, the links and the radio medium run compiled with mypyc while the build is today's source
(:mod:`base.native`), and pure Python otherwise: the same operations in the same order, so the same trajectories, bit
for bit. The physics (pymunk), the walls, the proximity sensor and the faults always run pure Python.
"""

from base.native import use_compiled as _use_compiled

_use_compiled("worldsim", __path__)
