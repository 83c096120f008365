"""torchrun worker: Adafactor steps on FSDP2-sharded parameters against the same steps unsharded.

Writes `<out>/rank<N>.json` with, per optimizer, the largest difference from the unsharded run or the error.
"""

import gc
import json
import os
import sys
from pathlib import Path

import torch
import torch.distributed as dist
from torch.distributed.device_mesh import init_device_mesh
from torch.distributed.fsdp import fully_shard
from transformers.optimization import Adafactor as StockAdafactor

from training.optim import Adafactor


def model(seed: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    # 7 rows do not split evenly over 2 ranks; the embedding and the 1-D biases cover the other state shapes
    return torch.nn.Sequential(torch.nn.Embedding(11, 6), torch.nn.Linear(6, 7), torch.nn.Tanh(),
                               torch.nn.Linear(7, 3))


def run(optimizer_cls, steps: int = 3) -> float:
    kwargs = {"lr": 1e-2, "scale_parameter": False, "relative_step": False, "warmup_init": False}
    reference, sharded = model(0), model(0)
    mesh = init_device_mesh("cpu", (dist.get_world_size(),))
    for layer in (sharded[1], sharded[3], sharded):
        fully_shard(layer, mesh=mesh)
    optimizers = [optimizer_cls(reference.parameters(), **kwargs), optimizer_cls(sharded.parameters(), **kwargs)]
    for step in range(steps):
        tokens = torch.arange(10).remainder(11 - step)  # the same batch on every rank
        for net, optimizer in zip((reference, sharded), optimizers):
            optimizer.zero_grad()
            net(tokens).pow(2).sum().backward()
            optimizer.step()
    return max((a.detach() - b.full_tensor().detach()).abs().max().item()
               for a, b in zip(reference.parameters(), sharded.parameters()))


def main(out: str) -> None:
    dist.init_process_group("gloo")
    result = {"world_size": dist.get_world_size()}
    for name, optimizer_cls in (("project", Adafactor), ("transformers", StockAdafactor)):
        try:
            result[name] = {"max_difference": run(optimizer_cls)}
        except Exception as error:  # noqa: BLE001 - the stock optimizer's failure is what is recorded
            result[name] = {"error": str(error).splitlines()[0]}
    Path(out, f"rank{dist.get_rank()}.json").write_text(json.dumps(result))
    dist.barrier()
    gc.collect()  # the failed stock step leaves gloo work holding tensors: release them before the group goes
    dist.destroy_process_group()
    os._exit(0)  # the results are written; skip interpreter teardown, where leftover gloo threads can abort


if __name__ == "__main__":
    main(sys.argv[1])
