"""One core and one thread for every benchmark here, set up the same way.

Importing this module asks the BLAS/OpenMP libraries for one thread, so it must come
before numpy is imported; `pin_to_one_core` then keeps the process on CPU 0.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_variable] = "1"


def pin_to_one_core() -> str:
    """Pin the process to CPU 0; says whether it could, for the report's header."""
    try:
        os.sched_setaffinity(0, {0})
    except (AttributeError, OSError) as error:
        return f"not pinned ({error})"
    return "pinned to CPU 0"
