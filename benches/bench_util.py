"""Small helpers shared by the benchmark scripts (run as ``python benches/NAME.py``, so this
folder is on ``sys.path``)."""

from __future__ import annotations

import os

import numpy as np


def jsonable(x):
    """``x`` with numpy arrays and scalars turned into lists and Python numbers, for json.dumps."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def load_average() -> float:
    """The 1-minute load average (NaN where the OS has none): printed beside timings, which a
    loaded machine distorts."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
