# Tiny CPU run of grpo/train.py (shell, text): a random-weight Gemma 3 and a small generated dataset,
# both built on first use, so it runs offline from a clean checkout in a minute or two:
#   python grpo/train.py --config configs/grpo_shell_text_tiny.yaml
# It checks the plumbing, not learning: the model is random.

# The tiny SFT warm-up's output (configs/sft_shell_text_tiny.yaml) when it has been run; otherwise the random
# tiny model in tiny_model_dir, built by models.tiny when absent (the SFT configs build the same one there).
model_name_or_path: runs/sft_shell_text_tiny
tiny_model_dir: runs/tiny_models/gemma3_test
tiny_model_family: gemma3
tiny_model_size: test
dtype: float32
use_peft: true                      # LoRA, merged into the saved model; the adapter alone goes to adapter/
lora_r: 8
lora_alpha: 16
lora_dropout: 0.0

domain: shell
modality: text
num_actions: 3
num_train_trajectories: 16
dataset_path: data/shell_tiny                  # shared with the tiny SFT configs; written when absent
generate_data_if_missing: true
# The same dataset as the tiny SFT configs generate (230 train, 50 validation, 50 test rows of five
# actions), so that running SFT then GRPO generates it once; prompts use the first num_actions of each.
generate_data_counts: [230, 50, 50]
generate_num_actions: 5
prompt_style: chain-of-thought
image_size: 112                     # the tiny model's processor works at 112 px: render no larger
reward_funcs: [shell_binary]
reward_weights: [1.0]

optim: adafactor
learning_rate: 1.0e-3               # large, so that a few steps visibly move a random model
per_device_train_batch_size: 2
gradient_accumulation_steps: 2
num_generations: 4                  # 2 x 2 = 4 completions per step on one process: one prompt x 4
max_steps: 4
beta: 0.04
loss_type: grpo
entropy_coef: 0.01                  # a random model earns reward 0 everywhere: the bonus keeps gradients non-zero
epsilon: 0.2
num_iterations: 1
scale_rewards: group
temperature: 1.0
top_p: 1.0
top_k: 0
max_completion_length: 16           # random weights never stop on their own: keep generations short
mask_truncated_completions: false
use_vllm: false
lr_scheduler_type: constant
warmup_steps: 0
max_grad_norm: 1.0
bf16: false                         # CPU: full precision
use_cpu: true
activation_checkpointing: false       # nothing to save on a model this small
seed: 0

output_dir: runs/grpo_shell_text_tiny
logging_steps: 1
report_to: []
log_completions: false
num_samples_to_save: 2
save_strategy: steps
save_steps: 2
save_total_limit: 2

cross_modal_eval: true
eval_every_steps: 2
eval_num_examples: 4
eval_modalities: [text, image]
eval_image_fraction: 0.5
eval_max_new_tokens: 16
eval_batch_size: 4
cross_modal_eval_on_start: true
