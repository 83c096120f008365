# Table 6.9's chess setting trained on text actions: the demo pipeline (see configs/demo.yaml) with the per-square
# reward, on a random-weight tiny Gemma 3; image actions held out.
output_dir: runs/demo_chess_text
seed: 0
num_threads: 2
domain: chess
trained_modality: text

data:
  train: 20000
  validation: 400
  test: 2000               # 500 distinct three-move openings need about 1,300 test games
  num_actions: 3
  trajectory_actions: 10   # games of ten moves, cut to their first three (there are too few distinct three-move games)
  image_size: 112

model:
  family: gemma3
  size: demo-narrow        # the demo model at half its MLP width: a warm-up step about 1.2x as fast
                           # (bench/model_size_bench.py) with as much learned per step; seeds 0-2 hand over at steps
                           # 300, 300, 250 and meet every target in 620-705 s (docs/four_settings.md). The figures
                           # in the comments below were measured at size `demo`

evaluation:
  limit: 500
  modalities: [text, image]
  batch_size: 100
  max_new_tokens: 200      # a three-move `update` trace with its FEN is at most 168 tokens; a model that does not
                           # stop writes to the budget, so the budget is most of the cost of an untrained stage
  samples_per_stage: 3

sft:
  num_demonstrations: 2500
  # `e2e4 P: 2 PPPPPPPP -> PPPP1PPP, 4 8 -> 4P3` per move: the rank each move changes, old then new, so every new
  # rank is an edit of text just written (seed 0: changed squares 74% at step 250; with `track`, a whole board
  # per move, 0-3% at step 120)
  demo_style: update
  # at 0.7 seed 1 handed over at step 250 (77.5% on validation, test 80.1% per square) and GRPO ended at 90.2%,
  # under the 90.9% game start; at 0.8 it goes on to step 300 (90.5%; test 91.4%, GRPO 93.0%)
  stop_at_accuracy: 0.8
  stop_metric: changed_square_accuracy  # a model that copies the initial board scores 91% per square here
  stop_check_every: 50       # a check decodes 100 boards (about 5 s); checks every 10 steps stop at the same step
                             # with the same weights (seed 0, at 0.7)
  stop_check_examples: 100
  stop_check_max_new_tokens: 200
  dtype: float32
  attn_implementation: sdpa
  max_steps: 400
  learning_rate: 3.0e-3
  lr_scheduler_type: linear
  warmup_steps: 20
  per_device_train_batch_size: 32
  max_length: 512
  logging_steps: 10
  bf16: false
  gradient_checkpointing: false  # as configs/demo.yaml: the same weights, faster on CPU
  use_cpu: true
  report_to: []
  disable_tqdm: false

grpo:
  num_train_trajectories: 2800   # of the 2,858 distinct three-move openings in the 20,000 training games
  prompt_style: chain-of-thought
  dtype: float32
  attn_implementation: sdpa
  optim: adafactor
  learning_rate: 5.0e-5
  lr_scheduler_type: constant
  warmup_steps: 0
  per_device_train_batch_size: 48   # 6 prompts x 8 completions a step: at 4 prompts a step (32) GRPO met the targets
                                   # at seed 0 only (seed 1 88.2% per square, seed 2 88.0%, a loss), and at 80 steps
                                   # of 4 prompts, as many prompts in all, still at seed 0 only; 6 met them at seeds
                                   # 0-2 on a slower CPU as 8 did, GRPO about 100 s shorter at seeds 0 and 1
                                   # (docs/four_settings.md)
  gradient_accumulation_steps: 1
  num_generations: 8
  max_steps: 60             # GRPO mends the final FENs the evaluator rejects, a few a step: seed 0 on a slower CPU
                            # from the same warm-up, 31 of 500 rejected for the final FEN -> 23 at 40 steps (per
                            # square 90.8%, under the 90.9% game start) -> 11 at 60 (92.4%)
  beta: 0.0
  loss_type: dapo
  scale_rewards: group
  temperature: 0.7          # as the shell recipe; at 1.0 (4 prompts a step) GRPO mostly cut invalid answers: changed
                           # squares 74% -> 77%, p = 0.29 (0.7: 74% -> 81%, p = 7e-6)
  top_p: 1.0
  top_k: 0
  max_completion_length: 200
  mask_truncated_completions: false
  max_grad_norm: 1.0
  bf16: false
  gradient_checkpointing: false  # as configs/demo.yaml: the same weights, faster on CPU
  use_cpu: true
  logging_steps: 1
  report_to: []
  log_completions: false
  num_samples_to_save: 2
  cross_modal_eval: true
  eval_every_steps: 20
  eval_num_examples: 32
  eval_modalities: [text, image]
  eval_max_new_tokens: 200
  eval_batch_size: 32
  cross_modal_eval_on_start: true
