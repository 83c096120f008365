"""SFT killed after a checkpoint and resumed ends where an uninterrupted run ends: same step, log and weights."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from safetensors.torch import load_file

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "TOKENIZERS_PARALLELISM": "false",
       "OMP_NUM_THREADS": "1"}
# sft_warmup/train.py, killed with SIGKILL right after checkpoint-KILL_AT is written (as a crash would leave it)
KILLED_AFTER_SAVE = """
import os, signal, sys
import trl
from transformers import TrainerCallback

class KillAfterSave(TrainerCallback):
    def on_save(self, args, state, control, **kwargs):
        if state.global_step == int(os.environ["KILL_AT"]):
            os.kill(os.getpid(), signal.SIGKILL)

init = trl.SFTTrainer.__init__
def killed_init(self, *args, **kwargs):
    init(self, *args, **kwargs)
    self.add_callback(KillAfterSave())
trl.SFTTrainer.__init__ = killed_init
from sft_warmup.train import main
sys.exit(main(sys.argv[1:]))
"""

pytestmark = pytest.mark.slow


def _log_history(out):
    """The trainer's log without wall-clock figures and the end-of-training `train_loss` (transformers averages it
    over the steps of the process that ends the run)."""
    history = json.loads((out / "trainer_state.json").read_text())["log_history"]
    return [{k: v for k, v in entry.items() if not k.endswith("time") and "runtime" not in k and "per_second" not in k
             and k != "train_loss"} for entry in history]


def test_killed_warm_up_resumes_to_what_an_uninterrupted_run_gives(tmp_path, shell_dataset_dir, tiny_gemma3_dir):
    def args(out):
        return ["--config", "configs/sft_shell_text_tiny.yaml", "--output_dir", str(out), "--dataset_path",
                str(shell_dataset_dir), "--model_name_or_path", str(tiny_gemma3_dir), "--num_actions", "3",
                "--num_demonstrations", "16", "--per_device_train_batch_size", "4", "--max_steps", "4",
                "--save_strategy", "steps", "--save_steps", "2", "--logging_steps", "1"]

    out, whole = tmp_path / "run", tmp_path / "uninterrupted"
    killed = subprocess.run([sys.executable, "-c", KILLED_AFTER_SAVE, *args(out)], cwd=ROOT,
                            env={**ENV, "KILL_AT": "2"}, capture_output=True, text=True, timeout=600)
    assert killed.returncode == -9, killed.stderr[-2000:]
    assert (out / "checkpoint-2" / "trainer_state.json").is_file() and not (out / "model.safetensors").exists()
    saved = (out / "checkpoint-2" / "trainer_state.json").stat().st_mtime_ns

    for argv in (args(out) + ["--resume_from_checkpoint", "true"], args(whole)):
        result = subprocess.run([sys.executable, "sft_warmup/train.py", *argv], cwd=ROOT, env=ENV,
                                capture_output=True, text=True, timeout=600)
        assert result.returncode == 0, result.stderr[-2000:]
    assert (out / "checkpoint-2" / "trainer_state.json").stat().st_mtime_ns == saved, "steps 1-2 were redone"
    history = _log_history(out)
    assert history == _log_history(whole) and history[-1]["step"] == 4
    assert [entry["step"] for entry in history if "loss" in entry] == [1, 2, 3, 4]
    resumed, uninterrupted = load_file(out / "model.safetensors"), load_file(whole / "model.safetensors")
    assert resumed.keys() == uninterrupted.keys()
    assert all((resumed[k] == uninterrupted[k]).all() for k in resumed)
