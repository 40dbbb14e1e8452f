"""The participant's station: each session in a browser page served on 127.0.0.1 (:mod:`.server`), the
page's inputs read as events (:mod:`.protocol`); the simulation stays in Python."""
