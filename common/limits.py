"""Ranges that more than one loader checks, defined once (the recipe checks them; plans,
cell configs and the decision refer to the same numbers)."""
from __future__ import annotations

# The decision threshold t: accept when P(conform) >= t, reject when P(not conform) >= t.
# At or below 0.5 one measurement could be both; at 1 nothing is ever decided. Open interval.
THRESHOLD_RANGE = (0.5, 1.0)

# Sensor size: the largest area-scan sensors sold are ~150 MP (14204 x 10652 px); a bigger
# number is a typo, and the simulated camera would try to allocate it.
MAX_SENSOR_SIDE_PX = 30_000
MAX_SENSOR_PIXELS = 250_000_000

# Pixel pitch is given in mm: a value above 1 mm is a pitch written in micrometres.
MAX_PIXEL_PITCH_MM = 1.0

# Hard upper bound of one ``delay`` of the sequencer (s): a longer wait is a plan error, not a
# wait. The engine's messages (controller/sequencer/messages.py) and a plan's ``window_s``
# (planner/plan_reader.py) check it.
MAX_DELAY_S = 3600.0

# Hard upper bound of every device and handshake timeout of a cell config (s): a timeout is a
# bound for a fault, and one much longer is a typo (1e300 overflowed every OS timer the drivers
# wait on: threading, futures and sockets refuse timeouts above ~9.2e9 s).
MAX_TIMEOUT_S = 86400.0
