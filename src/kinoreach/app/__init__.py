"""The applications: the command line and batch runs on Dask."""
