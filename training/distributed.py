"""Several processes: FSDP on CPU processes, and one decision taken by all of them."""

from __future__ import annotations

import logging

logger = logging.getLogger(__name__)


def enable_fsdp_on_cpu(training_args) -> bool:
    """Make `fsdp` settings take effect when the processes run on CPU (gloo); returns whether it did.

    accelerate only turns FSDP on for accelerator types (its CPU type ignores the FSDP plugin and silently runs
    DDP), although FSDP2's `fully_shard` itself runs on a CPU device mesh. So that a run launched with
    `torchrun --nproc_per_node 2 ... --use_cpu true --fsdp ...` shards as it would on GPUs (the same sharded
    optimizer step, the same gathered save), the processes' shared state is marked as multi-device before the
    trainer builds its Accelerator, which then takes its FSDP branch; the device stays the CPU. Call it right
    after the training arguments are parsed.
    """
    from accelerate.state import PartialState
    from accelerate.utils import DistributedType

    if training_args.fsdp_plugin_args is None or training_args.world_size < 2:
        return False
    state = PartialState()
    if state.device.type != "cpu" or state.distributed_type != DistributedType.MULTI_CPU:
        return False
    PartialState._shared_state["distributed_type"] = DistributedType.MULTI_GPU
    logger.info("FSDP over %d CPU processes (gloo)", training_args.world_size)
    return True


def decide_on_main(decide):
    """`decide()` run on the main process only, its (picklable) result returned on every process."""
    from accelerate import PartialState
    from accelerate.utils import broadcast_object_list

    state = PartialState()
    value = [decide() if state.is_main_process else None]
    if state.num_processes > 1:
        broadcast_object_list(value, from_process=0)
    return value[0]


def end_processes() -> None:
    """At the end of a run: close the process group (a gloo process that exits with it open can abort in its
    teardown, failing a finished run). Only entry points call it: in-process callers may train again."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()
