"""The command line and the batch machinery: a thin click layer (cli), presets (config), batches on this machine (batch, jobs) or a Dask cluster (dask), the benchmark (bench)."""
