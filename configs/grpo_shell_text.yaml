# GRPO on Shell Game (text) for Gemma 3 4B IT: the paper's run (Table 6.2). Launch with
#   accelerate launch --config_file configs/accelerate/single_gpu.yaml grpo/train.py --config configs/grpo_shell_text.yaml
# Settings from Table 6.2: optimizer, learning rate, batch, gradient accumulation, group size, 10,000 ten-action
# trajectories. Every other setting is written out here (not left to TRL's defaults), each with the reason.

# --- model -------------------------------------------------------------------------------------------------
# The SFT warm-up's output (sft_warmup/train.py --config configs/sft_gemma3_4b_shell_text.yaml).
# The paper starts this run from google/gemma-3-4b-it itself; set that to reproduce it without a warm-up.
model_name_or_path: runs/sft_gemma3_4b_shell_text
dtype: float32                       # fp32 master weights: at lr 1e-7..5e-7 an update is below bfloat16's
                                     # resolution for >99% of the weights (training/precision.py); bf16: true
                                     # below computes in bfloat16 (autocast) while Adafactor steps float32
attn_implementation: sdpa            # the same attention as eager on Gemma 3's masks, without the score matrix;
                                     # eager would go to the language model only, never to the vision tower
use_peft: false                      # full fine-tuning, which Adafactor's small optimizer state makes fit one GPU
trust_remote_code: false             # Gemma 3 is in transformers itself: no remote code

# --- data and task -----------------------------------------------------------------------------------------
domain: shell
modality: text
num_actions: 10
num_train_trajectories: 10000
dataset_path: null                   # null: the official MET-Bench training data; or a python -m data_gen folder
prompt_style: chain-of-thought
reward_funcs: [shell_binary]
reward_weights: [1.0]                # one reward, unweighted: the benchmark metric itself

# --- paper's hyperparameters (Table 6.2) ------------------------------------------------------------------
optim: adafactor
learning_rate: 1.0e-7
per_device_train_batch_size: 4
gradient_accumulation_steps: 16
num_generations: 8
effective_batch_size: 64             # Table 6.2's completions per optimizer step: with N processes pass
                                     # --gradient_accumulation_steps 16/N (start-up refuses another product)
# TRL generates for the whole accumulation window at once: 4 x 16 = 64 completions per optimizer
# step = 8 prompts x 8 generations (generation_batch_size and steps_per_generation are derived from it).
num_train_epochs: 1                  # 10,000 prompts / 8 per step = 1250 steps; the paper trains "until convergence"

# --- GRPO settings the paper does not give ----------------------------------------------------------------
beta: 0.04                           # KL to the reference policy: TRL's default when the paper's runs were made. It
                                     # costs a reference model (loaded in bfloat16, grpo/reference.py: 8.6 GB) and
                                     # its forward pass per step; both are budgeted in the README's estimate
loss_type: grpo                      # the original sequence-normalised GRPO objective (TRL's default of that time)
entropy_coef: 0.0                    # no entropy bonus: the KL term already keeps the policy close
epsilon: 0.2                         # PPO-style ratio clipping of the GRPO paper
num_iterations: 1                    # one policy update per generation: on-policy, as in the paper's TRL setup
scale_rewards: group                 # advantages divided by the group's reward spread (original GRPO)
temperature: 1.0                     # unmodified sampling so that groups of 8 differ enough to give a signal
top_p: 1.0                           # no nucleus truncation
top_k: 0                             # no top-k truncation
max_completion_length: 512           # a ten-swap trace is ~100-250 Gemma tokens (bench/gpu_estimate.py):
                                     # 2-5x headroom, and half the KV cache and decode steps of 1024
mask_truncated_completions: false    # a trace cut off before its answer earns reward 0, which discourages rambling
# TRL 1.16 has no max_prompt_length: prompts (at most ten actions, or ten 256-token images) are never truncated.
use_vllm: false                      # set true (pip install -e '.[vllm]') with vllm_mode colocate or server for faster sampling
vllm_mode: colocate                  # with use_vllm: vLLM shares the training GPU (server: a separate trl vllm-serve)
vllm_max_model_length: 2048          # prompt + max_completion_length with headroom (bench/gpu_estimate.py); unset,
                                     # vLLM reserves for Gemma 3's 131,072-token context
vllm_gpu_memory_utilization: 0.3     # with use_vllm: vLLM's share of the GPU (its bf16 weights, 8.6 GB, and KV cache)
vllm_enable_sleep_mode: true         # with use_vllm: that share is given back while the trainer's ~60-70 GB are in use;
                                     # both at once would not fit 80 GB (bench/gpu_estimate.py)
lr_scheduler_type: constant          # the paper names no schedule; a constant rate suits training until convergence
warmup_steps: 0                      # no warm-up: the rate is already tiny and the policy starts from a trained model
max_grad_norm: 1.0                   # gradient-norm clipping at 1.0, the usual RL fine-tuning guard against spikes
bf16: true                           # bfloat16 autocast over the float32 weights
activation_checkpointing: true       # keeps one layer input per layer of the micro-batch being trained and recomputes
                                     # the rest in the backward pass (activations live per micro-batch, not per window)
seed: 42                             # fixed, so that a rerun draws the same samples and data order

# --- logging, checkpoints ----------------------------------------------------------------------------------
output_dir: runs/grpo_gemma3_4b_shell_text
logging_steps: 1                     # one line per optimizer step: each step is one fresh generation
report_to: [tensorboard]
log_completions: false               # samples go to samples.jsonl instead (no rich console tables)
num_samples_to_save: 4
save_strategy: steps
save_steps: 50
save_total_limit: 3

# --- cross-modal evaluation (validation split, greedy, chain-of-thought) -----------------------------------
cross_modal_eval: true
eval_every_steps: 50
eval_num_examples: 200
eval_modalities: [text, image]
eval_image_fraction: 0.5
eval_max_new_tokens: 512            # as max_completion_length: a ten-swap trace is ~100-250 tokens
eval_batch_size: 16
cross_modal_eval_on_start: true
