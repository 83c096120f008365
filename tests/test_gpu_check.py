"""bench/gpu_check.py at the tiny scale on CPU: every phase of the GPU check, on one process and on two (torchrun,
gloo) under DDP and FSDP2."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHECK = str(ROOT / "bench" / "gpu_check.py")
ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "TOKENIZERS_PARALLELISM": "false",
       "OMP_NUM_THREADS": "1"}
FIELDS = {"phase", "ok", "seconds", "generation_seconds", "peak_memory_bytes", "weights_changed_fraction", "error",
          "world_size"}

pytestmark = pytest.mark.slow


def _check(out, *args, timeout=600):
    result = subprocess.run([sys.executable, CHECK, "--scale", "tiny", "--output", str(out), *args], cwd=ROOT,
                            env=ENV, capture_output=True, text=True, timeout=timeout)
    records = json.loads((out / "gpu_check.json").read_text())
    failed = [f"{r['phase']}: {r['error']}" for r in records if not r["ok"]]
    assert result.returncode == 0 and not failed, (failed, result.stderr[-3000:])
    return {r["phase"]: r for r in records}


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    """One tiny model and dataset for the three runs (`--work`: reused once complete)."""
    return tmp_path_factory.mktemp("gpu-check-work")


def _gpu_check():
    import importlib.util

    if "gpu_check" not in sys.modules:  # registered first: its dataclasses look their module up there
        spec = importlib.util.spec_from_file_location("gpu_check", CHECK)
        sys.modules["gpu_check"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["gpu_check"])
    return sys.modules["gpu_check"]


def test_extrapolation_scales_decoding_by_tokens_and_training_by_sequence_length():
    extrapolate = _gpu_check().extrapolate
    found = {"generation_seconds": 2.0, "train_step_seconds": 5.0, "completion_cap": 8, "max_completion_length": 512,
             "prompt_tokens": 120}
    # decoding 2 s x 512 / 8 tokens; the other 3 s x (120 + 512) / (120 + 8) positions
    assert extrapolate(found) == pytest.approx(2.0 * 64 + 3.0 * 632 / 128)
    assert extrapolate({**found, "completion_cap": 0}) is None
    assert extrapolate({**found, "prompt_tokens": None}) is None


def test_the_fsdp_config_copy_is_replaced_in_one_step_not_rewritten_in_place(tmp_path):
    """Both ranks write the FSDP2 copy of a config while the other may be reading it: a rank that reads while
    another writes must see a whole file, so the copy is replaced (a new file), never truncated and refilled."""
    config_file = _gpu_check()._config_file
    derived = tmp_path / "configs" / "grpo_shell_text_fsdp.yaml"
    derived.parent.mkdir()
    derived.write_text("earlier: copy\n")
    with derived.open() as reader:  # a rank that opened the copy before this rank writes it
        path = config_file("grpo_shell_text", "fsdp", tmp_path)
        assert reader.read() == "earlier: copy\n"
    assert Path(path) == derived and derived.read_text().endswith("fsdp: true\nfsdp_config:\n  version: 2\n")
    assert sorted(p.name for p in derived.parent.iterdir()) == ["grpo_shell_text_fsdp.yaml"]
    assert config_file("grpo_shell_text", "ddp", tmp_path) == str(ROOT / "configs" / "grpo_shell_text.yaml")


def test_one_process_runs_every_phase(tmp_path, work):
    out = tmp_path / "check"
    records = _check(out, "--work", str(work))
    assert list(records) == ["build", "vision_10", "vision_40", "vision_160", "generate_text", "generate_image",
                             "grpo_shell_text", "grpo_shell_image", "sft_lora", "sft_full", "grpo_full", "grpo_lora"]
    for record in records.values():
        assert FIELDS <= set(record) and record["world_size"] == 1
    for count in (10, 40, 160):
        details = records[f"vision_{count}"]["details"]
        assert details["images"] == count and details["attention"] == "sdpa"
        assert details["image_tokens"] == count * 16  # the tiny processor's 16 tokens per image
    for modality, completions in (("text", 8), ("image", 8)):
        generated = records[f"generate_{modality}"]
        assert generated["details"]["completions"] == completions and "tokens_per_second" in generated["details"]
        step = records[f"grpo_shell_{modality}"]
        details = step["details"]
        # the paper config's precision and optimizer, completions capped and the cap recorded
        assert (details["dtype"], details["reference_dtype"], details["optimizer"]) == (
            "torch.float32", "torch.bfloat16", "Adafactor")
        assert details["completion_cap"] == 8 and details["max_completion_length"] == 512
        # the step is recorded split into generation and the rest, with its extrapolation (the arithmetic is
        # checked on fixed figures above); how long any of it took is for bench/ to report
        assert "generation_seconds" in step and {"train_step_seconds", "extrapolated_seconds"} <= details.keys()
    for phase in ("sft_lora", "sft_full"):
        assert records[phase]["weights_changed_fraction"] > 0.4, phase
    for phase in ("sft_lora", "sft_full", "grpo_full", "grpo_lora"):
        assert records[phase]["details"]["loaded_back"], phase
    assert records["sft_lora"]["details"]["adapter_saved"] and records["sft_lora"]["details"]["trainable_dtype"] == (
        "torch.float32")
    table = (out / "gpu_check.md").read_text()
    assert table.count("\n| ") == 13 and "capped at 8 tokens" in table and "(extrapolated)" in table


@pytest.mark.parametrize("strategy", ["fsdp", "ddp"])
def test_two_gloo_processes_run_the_training_phases(tmp_path, work, strategy):
    out = tmp_path / "check"
    # FSDP2: the sharded saves, full and LoRA, of both stages' code; DDP: a GRPO step as configured and SFT
    phases = ["sft_lora", "grpo_full", "grpo_lora"] if strategy == "fsdp" else ["grpo_shell_text", "sft_lora"]
    records = _check(out, "--work", str(work), "--processes", "2", "--strategy", strategy, "--phases", *phases)
    assert [name for name in records if name != "build"] == phases
    for phase in phases:
        assert records[phase]["world_size"] == 2, phase
        assert records[phase]["details"]["distributed"] == ("FSDP" if strategy == "fsdp" else "MULTI_CPU"), phase
    for phase in set(phases) & {"sft_lora", "sft_full", "grpo_full", "grpo_lora"}:
        assert records[phase]["details"]["loaded_back"], phase
    assert records["sft_lora"]["weights_changed_fraction"] > 0.4
    for phase in set(phases) & {"grpo_full", "grpo_lora"}:  # the paper's optimizer steps the FSDP2 shards
        assert records[phase]["details"]["optimizer"] == "Adafactor", phase


def test_bad_options_are_refused_before_anything_runs(tmp_path, capsys):
    sys.path.insert(0, str(ROOT / "bench"))
    import gpu_check

    for args, message in ((["--strategy", "fsdp"], "--strategy fsdp needs --processes 2"),
                          (["--processes", "0"], "--processes must be at least 1"),
                          (["--completion-cap", "0"], "--completion-cap must be at least 1")):
        with pytest.raises(SystemExit) as exit_info:
            gpu_check.main(["--scale", "tiny", "--output", str(tmp_path / "out"), *args])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
        assert not (tmp_path / "out").exists()
