"""Parametric studies: grids of gaits, resumable sweeps (serial, local pool, Dask) and the
paper's figures. No ROS imports."""

from .evaluate import COLUMNS, evaluate, gait_of
from .grid import expand, parse_axis, point_key
from .runner import run_sweep
from .store import ResultStore, read_rows

__all__ = ["COLUMNS", "evaluate", "gait_of", "expand", "parse_axis", "point_key", "run_sweep",
           "ResultStore", "read_rows"]
