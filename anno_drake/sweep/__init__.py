"""Sweeps: many lab runs (scenarios, realism profiles, seeds, replacements) on Dask.

A sweep file names a lab and the axes to cross (`config.py`); each case runs the lab's script
in a child process under a time and a memory limit (`case.py`); the cases run on an embedded
Dask cluster or an existing one (`engine.py`) and end in a table and plots (`summary.py`).
"""
