"""One-line errors for every command line of the project: `error: <what is wrong>` on stderr and exit code 2.

Entry points return an int from `main()`; bad input (flags, config files, folders) raises UsageError or another
error whose message is one line, and `report_error` prints it.
"""

from __future__ import annotations

import argparse
import sys

USAGE_EXIT_CODE = 2


class UsageError(ValueError):
    """Bad input on a command line or in a config file, said in one line."""


def one_line(error: BaseException | str) -> str:
    """The first line of an error's message (its type's name when it has none)."""
    lines = str(error).strip().splitlines()
    return lines[0] if lines else type(error).__name__


def report_error(error: BaseException | str) -> int:
    """Print `error: <first line>` on stderr; returns the exit code for bad input."""
    print(f"error: {one_line(error)}", file=sys.stderr)
    return USAGE_EXIT_CODE


class OneLineErrors:
    """Mixin for argparse parsers (TRL's too): a parsing error raises UsageError instead of printing the usage."""

    def error(self, message: str):
        raise UsageError(message)


class ArgumentParser(OneLineErrors, argparse.ArgumentParser):
    """argparse.ArgumentParser whose errors (and its subcommands' errors) are UsageError."""


OUTPUT_DIR_FLAG = "--output-dir"
OUTPUT_DIR_ALIASES = ("--output", "--out", "--output_dir")


def add_output_dir(parser: argparse.ArgumentParser, **kwargs) -> argparse.Action:
    """The output folder of a project command: `--output-dir`, with the other spellings in use accepted as
    aliases (`--output`, `--out`, and TRL's `--output_dir`); parsed into `args.output_dir`."""
    return parser.add_argument(OUTPUT_DIR_FLAG, *OUTPUT_DIR_ALIASES, dest="output_dir", **kwargs)
