# `make demo`: the whole pipeline on the CPU with a random-weight tiny Gemma 3 VLM, text actions trained,
# image actions held out. Stage sections are passed to sft_warmup/train.py and grpo/train.py as their YAML
# (the pipeline fills in paths, domain, modality, num_actions, image_size and seed).
output_dir: runs/demo
seed: 0
num_threads: 2
domain: shell
trained_modality: text

data:
  train: 8000
  validation: 200
  test: 500
  num_actions: 10
  image_size: 112          # the tiny model's processor works at 112 px

model:
  family: gemma3
  size: demo

evaluation:
  limit: 500               # test examples per modality (official selection rule)
  modalities: [text, image]
  batch_size: 100
  max_new_tokens: 64       # a ten-swap `update` trace is 45 tokens; a random model never stops on its own
  samples_per_stage: 3

sft:
  num_demonstrations: 6000
  # `1 swap 2: ball 1 -> 2` per swap: four tokens, as many as the prompt's line of that swap, and the old
  # position restated right before the new one. All demonstrations are ten swaps long (no length curriculum), so
  # every step reads its swap at the same distance back.
  demo_style: update
  stop_at_accuracy: 0.9    # greedy validation accuracy at which the warm-up hands over to GRPO: it climbs from
                           # chance to 100% within 10-20 steps, somewhere between steps 50 and 200 by seed (seed 0
                           # with GRPO sampling at 1.0: from 80%, 81% -> 83% after GRPO; from 90%, 89% -> 93%)
  stop_check_every: 2      # checked every 5 steps it went from 75% to 99% between two checks, leaving GRPO
                           # too few wrong answers to show a significant gain
  stop_check_examples: 100
  stop_check_max_new_tokens: 64  # a ten-swap trace is 45 tokens
  dtype: float32
  attn_implementation: sdpa  # ~1.3x faster than eager on CPU; text sequences stay inside the 512-token window
  max_steps: 300           # a cap: the stop above comes first (linear decay over these steps)
  learning_rate: 3.0e-3
  lr_scheduler_type: linear
  warmup_steps: 20
  per_device_train_batch_size: 32
  max_length: 512
  logging_steps: 10
  bf16: false
  gradient_checkpointing: false  # TRL's default recomputes activations to save memory; on CPU at this size it
                                 # only costs time: the same weights, 1.1-1.2x slower (bench/gradient_checkpointing_bench.py)
  use_cpu: true
  report_to: []
  disable_tqdm: false

grpo:
  num_train_trajectories: 8000
  prompt_style: chain-of-thought
  dtype: float32
  attn_implementation: sdpa
  optim: adafactor
  learning_rate: 1.0e-4    # with a 10-step warm-up: Adafactor's first updates move every weight by about +-lr
  lr_scheduler_type: cosine  # decays to 0 by max_steps: Adafactor's updates do not shrink as the groups become all
                             # right (it normalises the gradient), and at a constant 1e-4 seed 1 went from 100% of
                             # its validation checks at step 80 to 80% at step 100
  warmup_steps: 10
  per_device_train_batch_size: 64    # 8 prompts x 8 completions per step
  gradient_accumulation_steps: 1
  num_generations: 8
  max_steps: 60            # 100 steps took the demo to 70% of its 10 minutes on a slower CPU; seeds 0-2 reach
                           # 99.8-100% at 60 as at 100 (README)
  beta: 0.0                # no reference model: saves a forward pass per step
  loss_type: dapo
  scale_rewards: group
  temperature: 0.7          # at 1.0 seed 0 kept one systematic slip (36 test answers) through all 100 steps, 89% ->
                           # 93%; at 0.7 the group's samples stay near the greedy answer GRPO is to correct: 89% -> 100%
  top_p: 1.0
  top_k: 0
  max_completion_length: 64
  mask_truncated_completions: false
  max_grad_norm: 1.0
  bf16: false
  gradient_checkpointing: false  # as the warm-up: TRL turns it on; the same weights to the last bit, and a GRPO
                                 # step 1.11x faster here, 1.04-1.11x in the other recipes
                                 # (bench/gradient_checkpointing_bench.py)
  use_cpu: true
  logging_steps: 1
  report_to: []
  log_completions: false
  num_samples_to_save: 2
  cross_modal_eval: true
  eval_every_steps: 20
  eval_num_examples: 64
  eval_modalities: [text, image]
  eval_max_new_tokens: 64
  eval_batch_size: 64
  cross_modal_eval_on_start: true
