"""Keep the memory a training step frees for the next step, instead of handing it back to the kernel (glibc).

PyTorch on CPU takes each activation from malloc. glibc serves a block above its mmap threshold with a fresh
mapping and unmaps it on free, so every step faults the pages of its activations in again and the kernel zeroes
each one: a chess image warm-up step took about 90,000 minor page faults a second. With mmap off and the heap
never trimmed, a freed block is reused by the next step. Which memory a tensor lives in changes, not what is
computed: the weights come out the same to the last bit (bench/allocator_bench.py measures both).

Set MET_GRPO_KEEP_FREED_MEMORY=0 to leave glibc's defaults. Elsewhere than on glibc this does nothing.
"""

from __future__ import annotations

import ctypes
import os
import sys

ENV = "MET_GRPO_KEEP_FREED_MEMORY"
M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
NEVER_TRIM = 2**31 - 1  # mallopt takes an int: a free top of the heap above 2 GiB is still given back

_applied: bool | None = None


def _mallopt():
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):  # musl and other C libraries without glibc's mallopt
        return None


def keep_freed_memory() -> bool:
    """Serve every allocation from the heap and keep what is freed there, once per process; whether it applies."""
    global _applied
    if _applied is None:
        mallopt = _mallopt()
        _applied = (os.environ.get(ENV, "1") != "0" and mallopt is not None
                    and mallopt(M_MMAP_MAX, 0) == 1 and mallopt(M_TRIM_THRESHOLD, NEVER_TRIM) == 1)
    return _applied
