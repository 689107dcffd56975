"""The onboard service's loop: what a vehicle gateway runs.

`config` (the service configuration), `sampler` (CAN values -> 1 Hz samples), `pipeline`
(one tick: estimate, forecasts, advice), `runner` (the loop on a live bus or a replayed
log), `payloads` (what is published), `state_store` (the saved state), `sd_notify`
(systemd's notifications).
"""
