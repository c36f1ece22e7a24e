"""The program: the click CLI (cli: the group and `main`; one module per verb, *_cmd; shared flags;
progress messages; startup), presets (config), batches on this machine (batch, jobs) or a Dask
cluster (dask), pictures (previews) and the benchmark (bench)."""
