# Tiny CPU run of the SFT warm-up: chess, image actions. Runs from a clean checkout: the data is generated under
# data/ and the tiny Gemma 3 model is built under runs/ when they are absent.
#   python sft_warmup/train.py --config configs/sft_chess_image_tiny.yaml
domain: chess
modality: image
# Five actions keep sequences short on CPU; the random-weight model only has to learn the answer format.
num_actions: 5
num_demonstrations: 200
demo_style: transcribe-then-track
# Shared with the tiny GRPO configs (same folder, same generation settings): generated once.
dataset_path: data/chess_tiny
generate_data_if_missing: true
generate_data_counts: [230, 50, 50]   # train, validation, test rows
image_size: 112
tiny_model_family: gemma3
tiny_model_size: test
tiny_model_dir: runs/tiny_models/gemma3_test

output_dir: runs/sft_chess_image_tiny
num_train_epochs: 3
per_device_train_batch_size: 8
# A random-weight model needs a high rate to pick up the format in under a hundred steps.
learning_rate: 3.0e-3
lr_scheduler_type: cosine
warmup_steps: 5
max_length: null
activation_checkpointing: false
bf16: false
logging_steps: 5
save_strategy: "no"
report_to: none
seed: 0
dataloader_num_workers: 0
