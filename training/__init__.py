"""What the two training entry points (sft_warmup/train.py, grpo/train.py) share: their command line (`args`), the
tiny model and dataset made when absent (`inputs`), the output-folder policy (`output_dir`) and checkpoints; the
precision check (`precision`), the optimizer (`optim`), the weight-change diagnostic (`weight_change`) and
multi-process helpers (`distributed`). SFT and GRPO both import it; it imports neither."""
