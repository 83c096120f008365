"""The machine record beside a run's seconds: CPU facts read from cpuinfo, a matmul probe, the report sentence."""

import json

import pytest
import torch

from common.machine import bf16_instructions, cpu_name, machine_description, matmul_gflops, probe_line

CPUINFO = ("processor\t: 0\nmodel name\t: AMD EPYC 9R14\nflags\t\t: fpu avx2 avx512f avx512_bf16\n\n"
           "processor\t: 1\nmodel name\t: AMD EPYC 9R14\nflags\t\t: fpu avx2 avx512f avx512_bf16\n")


def test_the_cpu_and_its_bfloat16_instructions_are_read_from_cpuinfo(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text(CPUINFO)
    assert cpu_name(str(info)) == "AMD EPYC 9R14"
    assert bf16_instructions(str(info)) == "avx512_bf16"
    info.write_text("flags\t\t: fpu avx2 avx512f\n")
    assert bf16_instructions(str(info)) == "none (bfloat16 emulated)"
    assert bf16_instructions(str(tmp_path / "absent")).startswith("unknown")
    assert cpu_name(str(tmp_path / "absent"))  # falls back to what platform reports


def test_the_probe_measures_a_throughput_and_leaves_the_thread_count_as_it_was():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        assert matmul_gflops(2, seconds=0.02, size=64) > 0
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)


@pytest.mark.parametrize("kwargs", [{"threads": 0}, {"threads": 1, "seconds": 0}, {"threads": 1, "size": 0}])
def test_the_probe_refuses_settings_it_cannot_measure(kwargs):
    with pytest.raises(ValueError):
        matmul_gflops(**kwargs)


def test_the_description_probes_one_thread_and_the_runs_count(tmp_path, monkeypatch):
    info = tmp_path / "cpuinfo"
    info.write_text(CPUINFO)
    monkeypatch.setattr("common.machine.matmul_gflops", lambda threads: 50.0 * threads)
    machine = machine_description(2, str(info))
    assert machine["cpu"] == "AMD EPYC 9R14" and machine["threads"] == 2
    assert machine["matmul_gflops"] == {"1": 50.0, "2": 100.0}
    assert machine_description(1, str(info))["matmul_gflops"] == {"1": 50.0}


def test_the_report_sentence_gives_the_probe_at_both_ends_of_the_run():
    start = {"cpu": "AMD EPYC", "logical_cpus": 2, "bf16_instructions": "avx512_bf16", "threads": 2,
             "matmul_gflops": {"1": 53.4, "2": 61.2}}
    end = {**start, "matmul_gflops": {"1": 85.9, "2": 161.7}}
    line = probe_line(start, end)
    assert "AMD EPYC, 2 logical CPUs, bfloat16 instructions: avx512_bf16" in line
    assert "61 GFLOP/s at 2 threads (53 at one) when the run began" in line
    assert "162 GFLOP/s at 2 threads (86 at one) before the report" in line
    single = probe_line({**start, "threads": 1, "matmul_gflops": {"1": 40.0}})
    assert "40 GFLOP/s at 1 thread when the run began;" in single


def test_the_command_prints_the_record_and_refuses_a_bad_thread_count(capsys):
    from common.machine import main

    assert main(["--threads", "1"]) == 0
    record = json.loads(capsys.readouterr().out)
    assert record["threads"] == 1 and record["matmul_gflops"]["1"] > 0
    with pytest.raises(SystemExit) as stop:
        main(["--threads", "0"])
    assert stop.value.code == 2 and "--threads must be at least 1" in capsys.readouterr().err
