"""Two real processes on CPU (torchrun, gloo): the README's DDP run of grpo/train.py, Adafactor on FSDP2 shards, and
one early-stop decision for every process (FSDP2 runs of both stages: tests/test_gpu_check.py). `accelerate launch
--cpu --num_processes 2` would start a single process here: these go through torchrun, and each run's run_info.json
says how many processes took part."""

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "TOKENIZERS_PARALLELISM": "false",
       "OMP_NUM_THREADS": "1"}
TORCHRUN = [sys.executable, "-m", "torch.distributed.run"]
FAST = ["--eval_num_examples", "2", "--eval_max_new_tokens", "8", "--max_completion_length", "8",
        "--eval_every_steps", "1"]

pytestmark = pytest.mark.slow


def _torchrun(args, timeout=420):
    command = [*TORCHRUN, "--standalone", "--nproc_per_node", "2", *args]
    result = subprocess.run(command, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-4000:]
    return result


def _readme_command() -> list[str]:
    """The README's two-process CPU command, as argv."""
    lines = [line for line in (ROOT / "README.md").read_text().splitlines()
             if line.startswith("torchrun --nproc_per_node 2 grpo/train.py")]
    assert len(lines) == 1, lines
    argv = shlex.split(lines[0])
    assert argv[:3] == ["torchrun", "--nproc_per_node", "2"]
    return argv[3:]


def _tensorboard_scalars(folder: Path, tag: str) -> list[tuple[int, float]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    found = []
    for events in folder.rglob("events.out.tfevents.*"):
        accumulator = EventAccumulator(str(events))
        accumulator.Reload()
        if tag in accumulator.Tags()["scalars"]:
            found += [(event.step, event.value) for event in accumulator.Scalars(tag)]
    return found


def test_the_readmes_two_process_command_runs_two_gloo_processes(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    from models.loading import load_model_and_processor

    out = tmp_path / "run"
    _torchrun([*_readme_command(), "--output_dir", str(out), "--model_name_or_path", str(tiny_gemma3_dir),
               "--dataset_path", str(shell_dataset_dir), "--max_steps", "1", "--save_steps", "1",
               "--report_to", "tensorboard", *FAST])
    info = json.loads((out / "run_info.json").read_text())
    assert info["world_size"] == 2
    lines = [json.loads(line) for line in (out / "cross_modal_eval.jsonl").read_text().splitlines()]
    assert sorted((line["step"], line["modality"]) for line in lines) == [
        (0, "image"), (0, "text"), (1, "image"), (1, "text")]
    history = json.loads((out / "checkpoint-1" / "trainer_state.json").read_text())["log_history"]
    steps = [entry for entry in history if "weights/changed_fraction" in entry]
    assert len(steps) == 1 and steps[0]["weights/changed_fraction"] > 0.5  # the DDP Adafactor step moved LoRA
    assert _tensorboard_scalars(out, "train/weights/changed_fraction") == [
        (1, pytest.approx(steps[0]["weights/changed_fraction"]))]
    model, _ = load_model_and_processor(str(out))
    assert not hasattr(model, "peft_config")


def test_adafactor_steps_fsdp2_shards_exactly_as_unsharded_weights(tmp_path):
    _torchrun([str(ROOT / "tests" / "workers" / "adafactor_fsdp2.py"), str(tmp_path)])
    for rank in (0, 1):
        result = json.loads((tmp_path / f"rank{rank}.json").read_text())
        assert result["world_size"] == 2
        assert result["project"]["max_difference"] < 1e-6
        # the failure this optimizer exists for: transformers' own Adafactor cannot step DTensor shards
        assert "mixed torch.Tensor and DTensor" in result["transformers"]["error"]


def test_sft_early_stop_is_decided_once_for_every_process(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    out = tmp_path / "sft"
    _torchrun([str(ROOT / "tests" / "workers" / "sft_early_stop.py"),
               "--config", str(ROOT / "configs" / "sft_shell_text_tiny.yaml"), "--use_cpu", "true",
               "--model_name_or_path", str(tiny_gemma3_dir), "--dataset_path", str(shell_dataset_dir),
               "--output_dir", str(out), "--num_demonstrations", "32", "--per_device_train_batch_size", "2",
               "--max_steps", "6", "--stop_at_accuracy", "0.5", "--stop_check_every", "2",
               "--stop_check_examples", "2", "--logging_steps", "1"])
    stopped = [json.loads((out / f"stopped_rank{rank}.json").read_text()) for rank in (0, 1)]
    assert [entry["global_step"] for entry in stopped] == [2, 2]
    assert {entry["world_size"] for entry in stopped} == {2}
    checks = [json.loads(line) for line in (out / "warmup_checks.jsonl").read_text().splitlines()]
    assert [check["step"] for check in checks] == [2]  # decoded once, on the main process
    assert json.loads((out / "run_info.json").read_text())["world_size"] == 2
