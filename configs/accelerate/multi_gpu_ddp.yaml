# Data parallel over all GPUs of one machine; set num_processes to the GPU count (or pass --num_processes).
# The effective batch is num_processes x per_device_train_batch_size x gradient_accumulation_steps completions,
# which must stay a multiple of num_generations.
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
