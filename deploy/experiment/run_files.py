"""The names of the files and folders in a run's output directory, in one place.

A run directory holds what the experiment writes (summary, trace, events, scene, plots), the scenario it ran,
and over Zenoh the bus credentials; a sweep adds one error file to a run that failed.
"""

from __future__ import annotations

SUMMARY_FILE = "summary.json"
"""The run's figures: the typed record of :mod:`deploy.experiment.summary`."""
TRACE_FILE = "trace.csv"
"""One row per robot per step: pose, state, label, SoC, alive."""
EVENTS_FILE = "events.csv"
"""The run's events: state changes of note, faults, losses."""
SCENE_FILE = "scene.json"
"""What a viewer needs before the first step: the targets, the charger, the tolerances."""
SCENARIO_FILE = "scenario.toml"
"""The scenario the run ran, written by the launcher (what a replay or a rerun reads back)."""
SOC_PLOT_FILE = "soc.png"
"""Every robot's SoC over time (the paper's Fig. 5)."""
AVAILABILITY_PLOT_FILE = "availability.png"
"""The pattern measures over time (the paper's Fig. 6 and 7)."""
AUTH_DIR = "bus-auth"
"""Over an authenticated bus: the router's password dictionary and each process's credentials."""
ERROR_FILE = "error.txt"
"""In a sweep's run directory: the one-line error of a run that failed."""
