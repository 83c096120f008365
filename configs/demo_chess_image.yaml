# `make demo`: the whole pipeline on the CPU with a random-weight tiny Gemma 3 VLM, text actions trained,
# image actions held out. Stage sections are passed to sft_warmup/train.py and grpo/train.py as their YAML
# (the pipeline fills in paths, domain, modality, num_actions, image_size and seed).
output_dir: runs/demo_chess_image
seed: 0
num_threads: 2
domain: chess
trained_modality: image

data:
  train: 8000
  validation: 200
  test: 500
  num_actions: 3
  image_size: 112          # the tiny model's processor works at 112 px

model:
  family: gemma3
  size: demo

evaluation:
  limit: 500               # test examples per modality (official selection rule)
  modalities: [text, image]
  batch_size: 100
  max_new_tokens: 128      # a ten-swap trace is ~106 tokens; a random model never stops on its own
  samples_per_stage: 3

sft:
  num_demonstrations: 6000 # enough to learn the task in 3 epochs; the accuracy stop below ends it earlier
  demo_style: transcribe-then-track  # each swap restated, then the new ball position (the default style)
  min_num_actions: 1       # lengths 1-10: the one-swap update first, then chains of it
  stop_at_accuracy: 0.8    # greedy validation accuracy at which the warm-up hands over to GRPO; with seed 0
                           # it sits near chance (~33%) from step 70 to 400, then climbs; it stops at step 510 (86%)
  stop_check_every: 10
  stop_check_examples: 100
  stop_check_max_new_tokens: 128
  dtype: float32
  attn_implementation: sdpa  # ~1.3x faster than eager on CPU; text sequences stay inside the 512-token window
  num_train_epochs: 3
  learning_rate: 3.0e-3
  lr_scheduler_type: linear
  warmup_steps: 20
  per_device_train_batch_size: 32
  max_length: 512
  logging_steps: 10
  bf16: false
  use_cpu: true
  report_to: []
  disable_tqdm: false

grpo:
  num_train_trajectories: 8000
  prompt_style: chain-of-thought
  dtype: float32
  attn_implementation: sdpa
  optim: adafactor
  learning_rate: 5.0e-5    # Adafactor's first updates move every weight by about +-lr: 5e-4 wrecks the warm-up in one step
  lr_scheduler_type: constant
  warmup_steps: 0
  per_device_train_batch_size: 32    # 4 prompts x 8 completions per step
  gradient_accumulation_steps: 1
  num_generations: 8
  max_steps: 60
  beta: 0.0                # no reference model: saves a forward pass per step
  loss_type: dapo
  scale_rewards: group
  temperature: 1.0
  top_p: 1.0
  top_k: 0
  max_completion_length: 128
  mask_truncated_completions: false
  max_grad_norm: 1.0
  bf16: false
  use_cpu: true
  logging_steps: 1
  report_to: []
  log_completions: false
  num_samples_to_save: 2
  cross_modal_eval: true
  eval_every_steps: 20
  eval_num_examples: 64
  eval_modalities: [text, image]
  eval_max_new_tokens: 128
  eval_batch_size: 64
  cross_modal_eval_on_start: true
