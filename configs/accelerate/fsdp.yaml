# FSDP2 with full state dicts, so checkpoints and the final model are ordinary safetensors folders. Adafactor
# steps the shards through training.optim.Adafactor; the final save (full or LoRA) gathers on every process.
# With float32 weights (dtype: float32) the shards stay float32 master weights and mixed_precision casts
# them to bfloat16 for compute.
# Table 6.2's effective batch (64 completions per optimizer step for text, 16 for image) is
# per_device_train_batch_size x gradient_accumulation_steps x num_processes: with N processes pass
# --gradient_accumulation_steps 16/N to grpo/train.py (the paper configs' effective_batch_size refuses
# any other product at start-up, naming the value to pass).
compute_environment: LOCAL_MACHINE
debug: false
distributed_type: FSDP
downcast_bf16: 'no'
enable_cpu_affinity: false
fsdp_config:
  fsdp_activation_checkpointing: false
  fsdp_auto_wrap_policy: TRANSFORMER_BASED_WRAP
  fsdp_cpu_ram_efficient_loading: true
  fsdp_offload_params: false
  fsdp_reshard_after_forward: true
  fsdp_state_dict_type: FULL_STATE_DICT
  fsdp_version: 2
machine_rank: 0
main_training_function: main
mixed_precision: bf16
num_machines: 1
num_processes: 8
rdzv_backend: static
same_network: true
use_cpu: false
