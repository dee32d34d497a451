"""Studies: sweeps and Monte Carlo over many runs, on Dask."""
