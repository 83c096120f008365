"""The one shape of both training entry points' main(): parse, prepare, train, end the process group."""

from __future__ import annotations

import logging

from common.cli import report_error


def run_entry_point(parse_args, prepare, train, argv: list[str] | None = None) -> int:
    """0 after training; 2 and one `error:` line when the command line, the config or the inputs are wrong."""
    from common.allocator import keep_freed_memory
    from training.args import input_errors
    from training.distributed import end_processes

    keep_freed_memory()
    try:
        script_args, training_args, model_args = parse_args(argv)
        logging.basicConfig(level=logging.INFO if training_args.should_log else logging.WARNING,
                            format="%(asctime)s %(levelname)s %(name)s: %(message)s")
        prepared = prepare(script_args, training_args, model_args)
    except input_errors() as error:
        return report_error(error)
    train(script_args, training_args, model_args, prepared)
    end_processes()
    return 0
