# Table 6.9's shell setting trained on image actions: the demo pipeline (see configs/demo.yaml) on swap images,
# text actions held out.
output_dir: runs/demo_shell_image
seed: 0
num_threads: 2
domain: shell
trained_modality: image

data:
  train: 8000
  validation: 200
  test: 500
  num_actions: 10
  image_size: 112          # the tiny model's processor works at 112 px

model:
  family: gemma3
  size: demo
  image_tokens: 4          # a swap image is three labels: 2 x 2 tokens read them, and an image action is then
                           # 11 prompt tokens, as many as one step of the demonstration below

evaluation:
  limit: 500               # test examples per modality (official selection rule)
  modalities: [text, image]
  batch_size: 100
  max_new_tokens: 160      # a ten-swap `numbered-update` trace is 115 tokens; a random model never stops on its own
  samples_per_stage: 3

perception:                # first, the benchmark's perception question: one swap image -> `1 swap 2`
  num_demonstrations: 4800
  stop_at_accuracy: 1.0    # on the three swap images of the validation split
  stop_check_every: 10
  stop_check_examples: 3
  stop_check_max_new_tokens: 8
  dtype: float32
  attn_implementation: sdpa
  num_train_epochs: 3      # a cap of 900 steps: it may sit at two swaps in three for hundreds of steps first
  learning_rate: 1.0e-3    # the random vision tower learns at this rate; at 2e-3 and above it may not at all
  lr_scheduler_type: constant
  warmup_steps: 0
  per_device_train_batch_size: 16
  logging_steps: 10
  bf16: false
  use_cpu: true
  report_to: []
  disable_tqdm: false

sft:
  num_demonstrations: 6000
  # `Move 3: image 3: green shells are 1 and 2, so 1 swap 2 with ball 1 -> 2` per swap image: eleven tokens, as
  # many as an image action of the prompt, so every step reads its image at the same distance back; the swap
  # (with the old position) is one token and the new position the next.
  demo_style: numbered-update
  stop_at_accuracy: 0.8    # greedy validation accuracy at which the warm-up hands over to GRPO
  stop_check_every: 4
  stop_check_examples: 100
  stop_check_max_new_tokens: 160  # a ten-swap trace is 115 tokens
  dtype: float32
  attn_implementation: sdpa  # ~1.3x faster than eager on CPU; text sequences stay inside the 512-token window
  max_steps: 400           # a cap: the stop above comes first (linear decay over these steps)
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
  learning_rate: 1.0e-4    # with a 10-step warm-up, as the text recipe: Adafactor's first updates move every weight by about +-lr
  lr_scheduler_type: constant_with_warmup
  warmup_steps: 10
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
  max_completion_length: 160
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
  eval_max_new_tokens: 160
  eval_batch_size: 64
  cross_modal_eval_on_start: true
