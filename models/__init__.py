"""Pure numerics of packtherm, one subpackage per job.

cell (parameters, interpolation, the TECM), identification (cell parameters from HPPC
logs), protocols (test schedules, synthetic logs), reference (the PyBaMM physics cell),
drive (vehicle, driver, cycles, drive simulation), style (driving-style features, PCA,
live tracker). Nothing here does I/O beyond reading a parameter file it is handed, starts
threads or imports `packtherm.drivers`/`packtherm.service`.
"""
