# SFT warm-up of Gemma 3 4B IT on chess, text actions: 1,000 synthetic demonstrations, as in the paper.
#   accelerate launch sft_warmup/train.py --config configs/sft_gemma3_4b_chess_text.yaml
model_name_or_path: google/gemma-3-4b-it
dtype: bfloat16              # the frozen base in bfloat16: LoRA trains float32 adapters at lr 1e-4 (full fine-tuning at
                             # this dtype is refused where updates would round away: training/precision.py)
attn_implementation: sdpa    # eager's score matrix over 4,096 patches x 40 images a batch would not fit; sdpa computes
                             # the same attention (tests/test_models_attention.py)
domain: chess
modality: text
num_actions: 10
num_demonstrations: 1000
demo_style: transcribe-then-track
dataset_path: data/chess
generate_data_if_missing: true

# LoRA on the language model's projections (models.lora); the merged model is saved in output_dir.
use_peft: true
lora_r: 16
lora_alpha: 32
lora_dropout: 0.05

output_dir: runs/sft_gemma3_4b_chess_text
# 1,000 short demonstrations: two epochs with a LoRA-sized rate is enough to fix the format without
# overfitting the 1,000 trajectories (the paper warms up only to make GRPO start from valid answers).
num_train_epochs: 2
learning_rate: 1.0e-4
lr_scheduler_type: cosine
warmup_steps: 0.05   # below 1: a share of the training steps
per_device_train_batch_size: 4
gradient_accumulation_steps: 4
# Image prompts hold 10 images of 256 tokens each: never cut them.
max_length: null
activation_checkpointing: true   # per micro-batch: each layer's input is kept, the rest recomputed
bf16: true   # turned off by sft_warmup.train when there is no GPU
logging_steps: 10
save_strategy: "no"
report_to: none
seed: 0
