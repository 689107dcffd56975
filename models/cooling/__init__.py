"""Closed-loop pack cooling: a chiller (`chiller`), a drive's load through a plant TECM with
the chiller's heat removal (`loop`), controllers on it (`thermostat`; the perfect-foresight
`oracle`; the service's own pre-cooling runs in `packtherm.service.offline`), and what a run
scores (`metrics`). Numerics only: no I/O (docs/cooling.md)."""
