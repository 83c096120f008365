"""What grpo/train.py's wrapping costs per GRPO step, next to a bare TRL GRPOTrainer, side by side in one run.

Both trainers get the same tiny model, data (the same prompts), reward, LoRA and GRPOConfig; the rounds
alternate bare / project so that machine load drifts hit both alike. The first step of each round is a
warm-up and is not counted. Then, separately, what one cross-modal evaluation adds.

    python bench/grpo_overhead_bench.py [--steps 4 --rounds 3 --evaluations 2]
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("HF_DATASETS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "configs",
                      "grpo_shell_text_tiny.yaml")


def step_timer():
    from transformers import TrainerCallback

    class StepTimer(TrainerCallback):
        def __init__(self):
            self.times, self._start = [], None

        def on_step_begin(self, args, state, control, **kwargs):
            self._start = time.perf_counter()

        def on_step_end(self, args, state, control, **kwargs):
            self.times.append(time.perf_counter() - self._start)

    return StepTimer()


def bare_trainer(script_args, training_args, model_args):
    """TRL as its documentation shows it: a Dataset of prompts, the reward function, GRPOTrainer."""
    import datasets
    from trl import GRPOTrainer

    from data_gen.loader import load_split
    from data_gen.prompts import build_prompt
    from data_gen.schema import select_prefixes
    from models.loading import load_model_and_processor
    from models.lora import lora_config_from_args
    from rewards import REWARDS

    rows = select_prefixes(list(load_split(script_args.domain, script_args.dataset_path, split="train",
                                           images=False)),
                           script_args.num_actions, script_args.num_train_trajectories)
    dataset = datasets.Dataset.from_list([
        {"prompt": build_prompt(row, script_args.domain, style=script_args.prompt_style)["prompt"],
         "final_state": row["final_state"], "initial_state": row["initial_state"]} for row in rows])
    model, processor = load_model_and_processor(model_args.model_name_or_path, dtype=model_args.dtype)
    return GRPOTrainer(model=model, reward_funcs=[REWARDS[n] for n in script_args.reward_funcs],
                       args=training_args, train_dataset=dataset, processing_class=processor,
                       peft_config=lora_config_from_args(model_args))


def timed_steps(trainer) -> list[float]:
    timer = step_timer()
    trainer.add_callback(timer)
    trainer.train()
    return timer.times[1:]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4, help="steps per round (the first is a warm-up)")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--evaluations", type=int, default=2, help="cross-modal evaluations to time")
    parser.add_argument("--eval-examples", type=int, default=4)
    parser.add_argument("--threads", type=int, default=1)
    options = parser.parse_args()

    import torch

    torch.set_num_threads(options.threads)
    from grpo.train import build_trainer, parse_args
    from training.inputs import prepare_inputs

    work = tempfile.mkdtemp(prefix="grpo-bench-")
    script_args, training_args, model_args = parse_args([
        "--config", CONFIG, "--output_dir", os.path.join(work, "out"), "--max_steps", str(options.steps),
        "--model_name_or_path", os.path.join(work, "tiny-model"), "--tiny_model_dir", os.path.join(work, "tiny-model"),
        "--dataset_path", os.path.join(work, "data"),
        "--save_strategy", "no", "--report_to", "none", "--cross_modal_eval", "false",
        "--num_samples_to_save", "0", "--eval_num_examples", str(options.eval_examples),
    ])
    prepare_inputs(script_args, training_args, model_args)
    bare_args = copy.deepcopy(training_args)
    bare_args.output_dir = os.path.join(work, "bare")

    bare, ours = [], []
    for round_index in range(options.rounds):
        bare += timed_steps(bare_trainer(script_args, bare_args, model_args))
        ours += timed_steps(build_trainer(script_args, training_args, model_args)[0])
        print(f"round {round_index + 1}/{options.rounds}: bare {statistics.median(bare):.3f} s/step, "
              f"grpo/train.py {statistics.median(ours):.3f} s/step", flush=True)
    ratio = statistics.median(ours) / statistics.median(bare)
    print(f"per-step median over {len(bare)} steps each: bare GRPOTrainer {statistics.median(bare):.3f} s, "
          f"grpo/train.py (callback off) {statistics.median(ours):.3f} s, ratio {ratio:.3f} (goal <= 1.10)")

    script_args.cross_modal_eval = True
    trainer, _ = build_trainer(script_args, training_args, model_args)
    from grpo.callbacks import CrossModalEvalCallback

    callback = next(cb for cb in trainer.callback_handler.callbacks if isinstance(cb, CrossModalEvalCallback))
    seconds = []
    for step in range(1, options.evaluations + 1):
        start = time.perf_counter()
        callback.evaluate(step)
        seconds.append(time.perf_counter() - start)
    settings = len(callback.settings)
    per_eval = statistics.median(seconds)
    print(f"cross-modal evaluation: {per_eval:.2f} s per evaluation ({settings} modalities x "
          f"{len(callback.source)} examples, {script_args.eval_max_new_tokens} new tokens) = "
          f"{per_eval / (settings * len(callback.source)):.3f} s per decoded example; every "
          f"{script_args.eval_every_steps} steps that adds {per_eval / script_args.eval_every_steps:.2f} s per step "
          f"({per_eval / script_args.eval_every_steps / statistics.median(ours):.0%} of a step here)")


if __name__ == "__main__":
    main()
