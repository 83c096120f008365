"""grpo/train.py end to end on the tiny configs (CPU, offline): LoRA, the cross-modal callback, and a kill followed
by a resume (two processes: tests/test_training_multiprocess.py)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from safetensors.torch import load_file

ROOT = Path(__file__).resolve().parents[1]
TRAIN = str(ROOT / "grpo" / "train.py")
ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_DATASETS_OFFLINE": "1", "TOKENIZERS_PARALLELISM": "false",
       "OMP_NUM_THREADS": "1"}
# Small everywhere: two examples per evaluation, short generations.
FAST = ["--eval_num_examples", "2", "--eval_max_new_tokens", "8", "--max_completion_length", "8",
        "--eval_every_steps", "1"]

pytestmark = pytest.mark.slow


def _config(domain, modality):
    return str(ROOT / "configs" / f"grpo_{domain}_{modality}_tiny.yaml")


def _run(args, timeout=600):
    result = subprocess.run(args, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr[-3000:]
    return result


def _eval_lines(out):
    return [json.loads(line) for line in (out / "cross_modal_eval.jsonl").read_text().splitlines()]


def _final_step(out):
    states = sorted(out.glob("checkpoint-*/trainer_state.json"), key=lambda p: int(p.parent.name.split("-")[1]))
    return json.loads(states[-1].read_text())["global_step"]


@pytest.fixture(scope="module")
def text_run(tmp_path_factory):
    """shell/text with LoRA from nothing prepared: no SFT output, so the tiny model is built in tiny_model_dir;
    the dataset is generated on first use."""
    root = tmp_path_factory.mktemp("grpo-text")
    out = root / "run"
    result = _run([sys.executable, TRAIN, "--config", _config("shell", "text"), "--output_dir", str(out),
                   "--model_name_or_path", str(root / "no-sft-output"), "--tiny_model_dir", str(root / "tiny-model"),
                   "--dataset_path", str(root / "data" / "shell"), "--max_steps", "2", *FAST])
    assert f"no model in {root / 'no-sft-output'}: starting from the tiny gemma3 model" in result.stderr
    return root, out


def test_text_run_saves_a_full_merged_model_and_its_adapter(text_run):
    from models.loading import load_model_and_processor

    root, out = text_run
    assert (out / "adapter" / "adapter_config.json").is_file()
    model, processor = load_model_and_processor(str(out))
    assert not hasattr(model, "peft_config") and processor is not None


def test_training_changed_the_weights(text_run):
    root, out = text_run
    base = load_file(root / "tiny-model" / "model.safetensors")
    trained = load_file(out / "model.safetensors")
    projections = [k for k in base if "language_model" in k and "q_proj.weight" in k]
    assert projections and any(not (base[k] == trained[k]).all() for k in projections)


def test_callback_logs_both_modalities_at_every_evaluation(text_run):
    _, out = text_run
    lines = _eval_lines(out)
    assert sorted((line["step"], line["modality"]) for line in lines) == [
        (s, m) for s in (0, 1, 2) for m in ("image", "text")]
    for line in lines:
        assert line["domain"] == "shell" and line["count"] == 2
        assert 0 <= line["accuracy_ci_lower"] <= line["accuracy"] <= line["accuracy_ci_upper"] <= 1
        assert 0 <= line["invalid_count"] <= line["count"]
    table = (out / "cross_modal_table.md").read_text()
    assert "BASE (step 0)" in table and "+ GRPO TEXT (step 2)" in table
    assert (out / "cross_modal_eval.png").stat().st_size > 0


def test_training_log_carries_grpo_diagnostics(text_run):
    _, out = text_run
    history = json.loads((out / "checkpoint-2" / "trainer_state.json").read_text())["log_history"]
    train_logs = [entry for entry in history if "loss" in entry]
    for key in ("rewards/shell_binary/mean", "rewards/shell_binary/std", "frac_reward_zero_std",
                "valid_answer_rate", "completions/mean_length"):
        assert all(key in entry for entry in train_logs), key
    assert any("cross_modal/shell-image/accuracy" in entry for entry in history)
    # the callback evaluates at every step here; its log must not swallow the step's training log
    assert sorted(entry["step"] for entry in train_logs) == [1, 2]
    samples = [json.loads(line) for line in (out / "samples.jsonl").read_text().splitlines()]
    assert samples and {"step", "completion", "reward", "valid", "target"} <= set(samples[0])
    final = json.loads((out / "trainer_state.json").read_text())  # beside the model, with the run's time
    assert final["global_step"] == 2 and final["log_history"][:len(history)] == history
    assert "train_runtime" in final["log_history"][-1]


def test_run_info_records_config_and_dataset(text_run):
    root, out = text_run
    info = json.loads((out / "run_info.json").read_text())
    assert info["config"]["script"]["domain"] == "shell"
    assert info["config"]["training"]["max_steps"] == 2
    assert info["config"]["model"]["model_name_or_path"] == str(root / "tiny-model")  # the model actually trained
    assert info["dataset_fingerprint"] and "commit" in info["git"]
    assert {"torch", "transformers", "trl", "peft"} <= set(info["packages"])


def _log_history(out):
    """The trainer's log of the final checkpoint, without the wall-clock figures."""
    state = json.loads(sorted(out.glob("checkpoint-*/trainer_state.json"),
                              key=lambda p: int(p.parent.name.split("-")[1]))[-1].read_text())
    return [{k: v for k, v in entry.items() if not k.endswith("time") and "runtime" not in k and "per_second" not in k}
            for entry in state["log_history"]]


def test_killed_image_run_resumes_to_what_an_uninterrupted_run_gives(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    def args(out):
        return [sys.executable, TRAIN, "--config", _config("shell", "image"), "--output_dir", str(out),
                "--model_name_or_path", str(tiny_gemma3_dir), "--dataset_path", str(shell_dataset_dir),
                "--max_steps", "3", "--save_steps", "1", "--save_total_limit", "5", *FAST]

    out, whole = tmp_path / "run", tmp_path / "uninterrupted"
    process = subprocess.Popen(args(out), cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 400
    while not (out / "checkpoint-1" / "trainer_state.json").exists():
        assert process.poll() is None and time.monotonic() < deadline, "no checkpoint before the process ended"
        time.sleep(0.2)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (out / "model.safetensors").exists()
    saved = {path: path.stat().st_mtime_ns for path in out.glob("checkpoint-*/trainer_state.json")}

    _run(args(out) + ["--resume_from_checkpoint", "true"])
    assert all(path.stat().st_mtime_ns == mtime for path, mtime in saved.items()), "steps before the kill were redone"
    _run(args(whole))
    assert _final_step(out) == _final_step(whole) == 3
    keys = [(line["step"], line["modality"]) for line in _eval_lines(out)]
    assert len(keys) == len(set(keys)), "a step's lines were written twice"
    assert sorted(keys) == [(s, m) for s in (0, 1, 2, 3) for m in ("image", "text")]
    assert sorted(_eval_lines(out), key=str) == sorted(_eval_lines(whole), key=str)
    assert _log_history(out) == _log_history(whole)
    samples = [json.loads(line)["step"] for line in (out / "samples.jsonl").read_text().splitlines()]
    assert samples == [json.loads(line)["step"] for line in (whole / "samples.jsonl").read_text().splitlines()]
    resumed, uninterrupted = load_file(out / "model.safetensors"), load_file(whole / "model.safetensors")
    assert resumed.keys() == uninterrupted.keys()
    assert all((resumed[k] == uninterrupted[k]).all() for k in resumed)


def test_qlora_on_cpu_defers_the_base_evaluation_and_says_so(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    out = tmp_path / "run"
    result = _run([sys.executable, TRAIN, "--config", _config("shell", "text"), "--output_dir", str(out),
                   "--model_name_or_path", str(tiny_gemma3_dir), "--dataset_path", str(shell_dataset_dir),
                   "--load_in_4bit", "true", "--eval_modalities", "text", "--max_steps", "1", *FAST])
    assert "cross-modal evaluation at step 0 skipped: bitsandbytes" in result.stderr
    assert [(line["step"], line["modality"]) for line in _eval_lines(out)] == [(1, "text")]
    assert (out / "adapter" / "adapter_config.json").is_file() and (out / "model.safetensors").is_file()


def test_language_only_grpo_leaves_every_vision_weight_as_it_was(tmp_path, tiny_gemma3_dir, shell_dataset_dir):
    from models.trainable import is_vision_parameter

    out = tmp_path / "run"
    _run([sys.executable, TRAIN, "--config", _config("shell", "image"), "--output_dir", str(out),
          "--model_name_or_path", str(tiny_gemma3_dir), "--dataset_path", str(shell_dataset_dir),
          "--use_peft", "false", "--trainable", "language", "--max_steps", "1", "--cross_modal_eval", "false",
          "--max_completion_length", "8"])
    before, after = load_file(tiny_gemma3_dir / "model.safetensors"), load_file(out / "model.safetensors")
    vision = [k for k in before if is_vision_parameter(k)]
    language = [k for k in before if not is_vision_parameter(k)]
    assert vision and language and before.keys() == after.keys()
    assert all((before[k] == after[k]).all() for k in vision)
    assert any(not (before[k] == after[k]).all() for k in language)
