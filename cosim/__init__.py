"""Co-simulation master of the shift-actuator FMUs.

Layers, each importing only those below it (tests/test_architecture.py):
``errors`` < ``engine`` (FMU instances, the stepping loop and its observers,
the libcosim driver) < ``setup`` (scenarios, systems, parameters, SSP, FMU
building) < ``analysis`` (runs, metrics, oracle and reference, comparison,
figures, report, benchmark) < ``compliance`` (the probes of ``cosim check``)
< ``studies`` (sweeps and Monte Carlo on Dask) <
``commands`` < ``cli``.
"""
