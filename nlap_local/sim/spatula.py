"""The spatula's blade and push geometry (spec 1.5, 1.7): one source for the simulator and the sweep oracles."""

from __future__ import annotations

BLADE_HALF = (0.0025, 0.025, 0.055)  # half extents: 0.005 m along the push, 0.05 m across, 0.11 m tall
BLADE_CLEARANCE = 0.003  # the blade's bottom sits 3 mm below the tool tip height, i.e. 3 mm above the table
PUSH_HEIGHT, PUSH_REST_HEIGHT = 0.005, 0.31  # tool tip height while pushing, and in free air
PUSH_START_OFFSET = 0.02  # the blade lands this far behind the commanded start
PUSH_END_OFFSET = 0.05  # and stops this far short of the commanded end
PUSH_SPEED = 0.001  # metres per physics step while pushing (~0.24 m/s, like the arm's slow speed)
FREE_SPEED = 0.005  # metres per physics step for the blade's vertical moves in free air
SPATULA_PARK = (0.0, 0.0, 1.5)  # where the blade waits, out of every camera's view
SPATULA_MASS = 10.0  # heavy, so pushed objects barely slow the blade between position resets
