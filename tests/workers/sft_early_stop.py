"""torchrun worker: sft_warmup/train.py with a stop check whose accuracy is fixed per process.

The random tiny model never reaches a stop accuracy, so the measurement is replaced: 1.0 on the main process
(stop), 0.0 elsewhere (go on). What is under test is that every process acts on the main process's decision.
Each process writes `<output_dir>/stopped_rank<N>.json` with the step its training ended at.
"""

import json
import os
import sys

from accelerate import PartialState
from trl import SFTTrainer

from sft_warmup import train as sft
from sft_warmup.early_stop import AccuracyStop


def main(argv: list[str]) -> int:
    AccuracyStop.measure = lambda self, model: {self.metric: 1.0 if PartialState().is_main_process else 0.0}
    original = SFTTrainer.train

    def train_and_record(self, *args, **kwargs):
        result = original(self, *args, **kwargs)
        path = os.path.join(self.args.output_dir, f"stopped_rank{self.args.process_index}.json")
        with open(path, "w") as handle:
            json.dump({"global_step": self.state.global_step, "world_size": self.args.world_size}, handle)
        return result

    SFTTrainer.train = train_and_record
    return sft.main(argv)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
