"""Suite-wide collection order, compiled modules kept across the suite's processes, one BLAS thread."""

from __future__ import annotations

import os
import sys

import pytest

# The suite starts a hundred-odd Python processes (the commands under test, evaluation and
# sweep workers). A machine that sets PYTHONDONTWRITEBYTECODE (this one and its CI do) would
# have each of them compile all of our modules again; the first one keeps them instead.
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
sys.dont_write_bytecode = False

# Two xdist workers and their runs' processes already use both cores: a BLAS that starts a
# thread per core in each of them only contends (the MRAN's matrices are small). One thread
# each, for the suite and the processes it starts (measured: the long EKF test 2.5 s, not 5.5 s).
for _blas in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas, "1")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    # The end-to-end runs first: pytest-xdist hands tests out in this order, and a long run
    # handed out last keeps one worker busy while the other has nothing left to do.
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
