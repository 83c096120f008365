# Data parallel over all GPUs of one machine; set num_processes to the GPU count (or pass --num_processes).
# Table 6.2's effective batch (64 completions per optimizer step for text, 16 for image) is
# per_device_train_batch_size x gradient_accumulation_steps x num_processes: with N processes pass
# --gradient_accumulation_steps 16/N to grpo/train.py (the paper configs' effective_batch_size refuses
# any other product at start-up, naming the value to pass).
compute_environment: LOCAL_MACHINE
debug: false
distributed_type: MULTI_GPU
downcast_bf16: 'no'
gpu_ids: all
machine_rank: 0
main_training_function: main
mixed_precision: bf16
num_machines: 1
num_processes: 8
rdzv_backend: static
same_network: true
use_cpu: false
