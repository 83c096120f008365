# `make transfer`: does GRPO on text actions carry over to image actions, and which recipe makes it?
# The trunk is a demo recipe (python -m pipeline.demo): Shell Game data, a tiny random Gemma 3 VLM, a perception
# warm-up that teaches it to read one action image (as a pretrained VLM can), an SFT warm-up on text
# demonstrations, then plain GRPO on text (the `plain` recipe). The `transfer` section names the recipes compared
# with plain text GRPO on the same 500 test trajectories per modality (python -m pipeline.transfer).
output_dir: runs/transfer
seed: 0
num_threads: 2
domain: shell
trained_modality: text

data:
  train: 8000
  validation: 200
  test: 500
  num_actions: 10
  image_size: 112

model:
  family: gemma3
  size: demo

evaluation:
  limit: 500
  modalities: [text, image]
  batch_size: 100
  max_new_tokens: 128
  samples_per_stage: 3

perception:                # one swap image -> its `x swap y` text (the benchmark's perception prompt)
  num_demonstrations: 4000 # action images of the first 400 training trajectories
  stop_at_accuracy: 1.0    # stop once every distinct validation image is read right
  stop_check_every: 10
  stop_check_examples: 30
  stop_check_max_new_tokens: 8
  dtype: float32
  attn_implementation: sdpa
  num_train_epochs: 3      # up to 750 steps: it tells two of the three swaps apart by step 70, then sits at 2/3 for
                           # hundreds of steps before the third (seed 0: 1.0 at step 510)
  learning_rate: 1.0e-3    # at 3e-3 the image path trains unstably and stalls at one class in three
  lr_scheduler_type: constant
  warmup_steps: 0
  per_device_train_batch_size: 16
  max_length: 512
  logging_steps: 10
  bf16: false
  use_cpu: true
  report_to: []
  disable_tqdm: false

sft:                       # the demo's text warm-up (configs/demo.yaml), checked every 5 steps
  num_demonstrations: 6000
  # `1 swap 2: ball 1 -> 2` per swap: four tokens, as many as the prompt's line of that swap, and the old
  # position restated right before the new one. All demonstrations are ten swaps long (no length curriculum), so
  # every step reads its swap at the same distance back.
  demo_style: update
  stop_at_accuracy: 0.85   # greedy validation accuracy at which the warm-up hands over to GRPO: it climbs from
                           # chance to 100% within 10-20 steps (seed 0, after the perception warm-up: step 200)
  stop_check_every: 5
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
  use_cpu: true
  report_to: []
  disable_tqdm: false

grpo:                      # plain text GRPO, the demo's at a constant rate and temperature 1.0; every GRPO recipe
                           # starts from this section
  num_train_trajectories: 8000
  prompt_style: chain-of-thought
  dtype: float32
  attn_implementation: sdpa
  optim: adafactor
  learning_rate: 1.0e-4    # with a 10-step warm-up: Adafactor's first updates move every weight by about +-lr
  lr_scheduler_type: constant_with_warmup
  warmup_steps: 10
  per_device_train_batch_size: 64    # 8 prompts x 8 completions per step
  gradient_accumulation_steps: 1
  num_generations: 8
  max_steps: 100
  beta: 0.0
  loss_type: dapo
  scale_rewards: group
  temperature: 1.0
  top_p: 1.0
  top_k: 0
  max_completion_length: 64
  mask_truncated_completions: false
  max_grad_norm: 1.0
  bf16: false
  use_cpu: true
  logging_steps: 1
  report_to: []
  log_completions: false
  num_samples_to_save: 2
  cross_modal_eval: false  # the recipes are compared on the test split; the representations are recorded per recipe
  cross_modal_eval_on_start: false

transfer:
  representations:
    limit: 200             # test trajectories whose hidden states are compared (text vs image prompt)
    batch_size: 25
  recipes:
    alignment:
      description: "text GRPO plus alignment_coef x KL(policy | text prompt || policy | image prompt) over each sampled completion"
      data: "text prompts with rewards from the final states (as plain); the image prompts of the same trajectories, unlabelled (their target is the model's own text-prompt distribution)"
      grpo:
        alignment_coef: 1.0
    mixed_trajectories:
      description: "GRPO with each trajectory shown all as text or all as images (half each)"
      data: "half the training trajectories as image prompts: rewards from the final states in both modalities (image labels are used)"
      grpo:
        modality: mixed
        image_fraction: 0.5
        mix_per: trajectory
    self_distillation:
      description: "after plain text GRPO, SFT on image prompts whose targets are the model's own correct text-prompt answers for the same trajectories"
      data: "image prompts of 3,000 training trajectories; targets: the plain model's greedy text-prompt answers, kept where correct (the final state filters them); no text prompts"
      after: plain
      sft: &distillation
        targets: self_text
        modality: image
        num_demonstrations: 3000
        self_text_max_new_tokens: 128
        self_text_batch_size: 100
        dtype: float32
        attn_implementation: sdpa
        num_train_epochs: 1
        learning_rate: 1.0e-3
        lr_scheduler_type: constant
        warmup_steps: 0
        per_device_train_batch_size: 32
        max_length: 1024
        logging_steps: 10
        bf16: false
        use_cpu: true
        report_to: []
        disable_tqdm: false
    self_distillation_vision:
      description: "as self_distillation, but only the vision tower and projector are trained (trainable: vision), so text prompts behave exactly as after plain"
      data: "image prompts of 2,000 training trajectories cut to 1-10 swaps, two epochs; targets as self_distillation"
      after: plain
      sft:
        <<: *distillation
        trainable: vision
        num_demonstrations: 2000
        min_num_actions: 1
        num_train_epochs: 2
        learning_rate: 3.0e-3
