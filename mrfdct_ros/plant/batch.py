"""kernels.run compiled with numba, for whole command sequences (BenchPlant.simulate).

Imported only by simulate(): the plant node steps in plain Python and never loads numba.
"""

from __future__ import annotations

import numba
from numba.extending import register_jitable

from mrfdct_ros.plant import kernels

__all__ = ['run']

# the compiled run() calls compiled versions of these same functions
for _kernel in (kernels.coil, kernels.measure, kernels.advance):
    register_jitable(_kernel)

run = numba.njit(cache=True)(kernels.run)
