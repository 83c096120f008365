"""What machine a run's seconds were measured on, and how fast it was at the time.

A shared CPU machine's speed moves with what else runs on its host, stage by stage: on one 2-core machine the
same demo gave the same figures with its warm-up 30% faster and its GRPO 28% slower than the day before, and its
second thread added nothing to one thread's matmul speed as the run began and nearly doubled it at the end. Stage
seconds alone cannot tell a slower recipe from a slower hour, so a run records a fixed float32 matmul probe beside
them; two runs' seconds compare only where their probes agree.
"""

from __future__ import annotations

import os
import platform
import time

PROBE_SIZE = 1024     # a 1024 x 1024 float32 matmul: 2.1 GFLOP, compute-bound on any CPU
PROBE_SECONDS = 0.5  # per thread count: a hundred-odd matmuls at 60 GFLOP/s, short beside any stage


def _cpuinfo(path: str) -> str | None:
    try:
        with open(path) as handle:
            return handle.read()
    except OSError:
        return None


def bf16_instructions(cpuinfo: str = "/proc/cpuinfo") -> str:
    """Which bfloat16 instructions the CPU reports: without them torch emulates bfloat16 matmuls, far slower."""
    text = _cpuinfo(cpuinfo)
    if text is None:
        return "unknown (no /proc/cpuinfo)"
    found = sorted(set(text.split()) & {"avx512_bf16", "amx_bf16"})
    return ", ".join(found) if found else "none (bfloat16 emulated)"


def cpu_name(cpuinfo: str = "/proc/cpuinfo") -> str:
    text = _cpuinfo(cpuinfo) or ""
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key.strip() == "model name" and value.strip():
            return value.strip()
    return platform.processor() or platform.machine() or "unknown"


def matmul_gflops(threads: int, seconds: float = PROBE_SECONDS, size: int = PROBE_SIZE) -> float:
    """Float32 matmul throughput at `threads` torch threads (GFLOP/s); torch's thread count is left as it was."""
    import torch

    if threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    if seconds <= 0 or size < 1:
        raise ValueError("the probe needs a positive duration and matrix size")
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        generator = torch.Generator().manual_seed(0)
        a = torch.randn(size, size, generator=generator)
        b = torch.randn(size, size, generator=generator)
        a @ b  # the first call allocates and picks the kernel
        count, started = 0, time.perf_counter()
        while True:
            a @ b
            count += 1
            elapsed = time.perf_counter() - started
            if elapsed >= seconds:
                break
    finally:
        torch.set_num_threads(before)
    return 2 * size**3 * count / elapsed / 1e9


def machine_description(threads: int, cpuinfo: str = "/proc/cpuinfo") -> dict:
    """The CPU, its logical CPUs and bfloat16 instructions, the run's thread count, and the matmul probe at one
    thread and at the run's count (their ratio shows how much the second thread gives on this host now)."""
    counts = sorted({1, threads})
    return {"cpu": cpu_name(cpuinfo), "logical_cpus": os.cpu_count(), "bf16_instructions": bf16_instructions(cpuinfo),
            "threads": threads, "matmul_gflops": {str(n): round(matmul_gflops(n), 1) for n in counts}}


def probe_line(start: dict, end: dict | None = None) -> str:
    """One sentence on the machine and its probe at the start (and end) of a run, for a report."""
    threads = str(start["threads"])

    def speeds(machine: dict) -> str:
        gflops = machine["matmul_gflops"]
        one = f" ({gflops['1']:.0f} at one)" if threads != "1" else ""
        return f"{gflops[threads]:.0f} GFLOP/s at {threads} thread{'s' if threads != '1' else ''}{one}"

    line = (f"Machine: {start['cpu']}, {start['logical_cpus']} logical CPUs, bfloat16 instructions: "
            f"{start['bf16_instructions']}. A float32 {PROBE_SIZE} x {PROBE_SIZE} matmul ran at {speeds(start)} "
            "when the run began")
    if end is not None:
        line += f" and {speeds(end)} before the report"
    return line + ("; seconds from two runs compare only where their probes agree (stages a rerun skipped keep "
                   "the seconds of the run that made them).")


def main(argv: list[str] | None = None) -> int:
    """`python -m common.machine [--threads N]`: the record a run writes, printed as JSON."""
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m common.machine", description=main.__doc__.split(": ", 1)[1])
    parser.add_argument("--threads", type=int, default=2, help="the run's torch thread count (default 2)")
    args = parser.parse_args(argv)
    if args.threads < 1:
        parser.error("--threads must be at least 1")
    print(json.dumps(machine_description(args.threads)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
