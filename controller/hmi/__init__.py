"""``viper hmi``: the operator's station, a web page served on loopback (docs/hmi.md).

- station.py: the station (the cell, the engine, the results store, the run thread) that
  the page commands; live.py: what the page shows, fed by the cycle's documents and the
  PackML machine's transitions; users.py: the users file and logins; audit.py: every
  command with its user; app.py: the FastAPI application; static/: the page.
"""
