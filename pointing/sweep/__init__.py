"""`pointing sweep`: many seeds on many configs, each an ordinary run directory, and their spread.

plan (the (config, seed) grid, each config fixed as read), task (one run, as `pointing run`
makes it), engines (local processes or Dask), stop (a signal noted while the runs go),
targets and aggregate (the statistics over a config's runs), report (sweep.json, checked as
it is read back, the table, sweep.png), command (the CLI's glue).
"""
