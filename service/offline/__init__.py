"""The offline application's reports and plots, behind the commands (`packtherm.service.commands`).

Driving styles (`style_report`, `style_table`), forecasts (`forecast_inputs`,
`forecast_report`), the demo's summary (`demo_report`), drive and estimate plots, the
physics-reference cache, and the one-line notes a command prints.
"""
