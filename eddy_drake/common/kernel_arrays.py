"""Arrays handed to numba kernels: one layout, one dtype, writeable.

numba compiles one machine-code specialisation of a kernel (and of every kernel it calls) per
argument type, and an array's type includes its layout (C-contiguous or not) and whether it is
read-only.  A read-only array (a broadcast view, a model's frozen array, a Drake output) or a
strided view reaching a kernel that is otherwise called with fresh C arrays costs a second full
compile on first use, as long as the first for the larger solvers.  Python wrappers pass their
array arguments through ``kernel_array``; it copies only when the array is not already so.
"""

from __future__ import annotations

import numpy as np


def kernel_array(value, dtype=float) -> np.ndarray:
    """``value`` as a C-contiguous, writeable ndarray of ``dtype`` (a copy only when needed)."""
    array = np.ascontiguousarray(value, dtype=dtype)
    return array if array.flags.writeable else array.copy()
