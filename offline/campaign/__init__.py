"""Robustness campaigns on Dask (issue 15)."""
