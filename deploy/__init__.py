"""How things start and what a run measures: the shell around the firmware and the world, in rooms by role.

The rooms, bottom up: ``config`` (what a user writes), ``experiment`` (the step driver and what a run measures), ``bus``
(everything Zenoh), ``views`` (drawing), ``processes`` (the launcher and the process entry points), then ``testing``
(the pytest plugin) and ``tools``. A module imports only its own room and those below it (tests/test_layers.py).
"""
