"""Freed memory kept in the process (common/allocator.py): on by default, off under its environment variable, and
what it changes: a freed block is reused instead of faulted in afresh. Each check runs in a fresh process, since
the setting holds for a whole process."""

import os
import subprocess
import sys

import pytest

from common.allocator import ENV

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# allocate, fill and free a 64 MiB tensor 30 times; print whether the setting applied and the page faults taken
# by the last 10. The first fills may still grow the heap (a small allocation can land above a freed block), as a
# training run's first steps do; what the setting promises is the steady state after them.
FAULTS = """
import resource, torch
from common.allocator import keep_freed_memory
applied = keep_freed_memory()
for fill in range(30):
    if fill == 20:
        before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    block = torch.ones(16 * 1024 * 1024)
    del block
print(applied, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _run(setting: str | None) -> tuple[str, int]:
    env = {k: v for k, v in os.environ.items() if k != ENV}
    if setting is not None:
        env[ENV] = setting
    out = subprocess.run([sys.executable, "-c", FAULTS], env=env, cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_freed_blocks_are_reused_instead_of_faulted_in_again():
    applied, kept = _run(None)
    switched_off, default = _run("0")
    assert (applied, switched_off) == ("True", "False")
    pages = 64 * 1024 * 1024 // os.sysconf("SC_PAGE_SIZE")
    assert default >= 10 * pages  # glibc maps each 64 MiB block afresh: its pages fault in at every fill
    assert kept < pages           # kept: the same memory again, already faulted in


def test_it_applies_once_per_process(monkeypatch):
    from common import allocator

    calls = []
    monkeypatch.setattr(allocator, "_applied", None)
    monkeypatch.setattr(allocator, "_mallopt", lambda: (lambda option, value: calls.append(option) or 1))
    monkeypatch.delenv(ENV, raising=False)
    assert allocator.keep_freed_memory() and allocator.keep_freed_memory()
    assert calls == [allocator.M_MMAP_MAX, allocator.M_TRIM_THRESHOLD]


def test_without_glibc_it_does_nothing(monkeypatch):
    from common import allocator

    monkeypatch.setattr(allocator, "_applied", None)
    monkeypatch.setattr(allocator, "_mallopt", lambda: None)
    monkeypatch.delenv(ENV, raising=False)
    assert allocator.keep_freed_memory() is False
