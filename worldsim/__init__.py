"""The world: pymunk physics, battery, charger and radio medium (range, bearing, MTU, faults).

It knows bodies, batteries and frames, never the firmware's states or the pattern: it imports neither the firmware nor
the shell (tests/test_layers.py). What a run achieved is measured outside, in :mod:`deploy.experiment`.
"""
