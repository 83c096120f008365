"""`python -m models tiny --family gemma3 --size test --output-dir DIR`: build a tiny offline VLM."""

from __future__ import annotations

import sys

from common.cli import ArgumentParser, UsageError, add_output_dir, report_error
from common.constants import TINY_FAMILIES, TINY_SIZES


def _parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m models", description="Model utilities.")
    commands = parser.add_subparsers(dest="command", required=True)
    tiny = commands.add_parser("tiny", help="build a tiny random-weight VLM of a real family")
    tiny.add_argument("--family", choices=TINY_FAMILIES, default="gemma3")
    tiny.add_argument("--size", choices=TINY_SIZES, default="test")
    add_output_dir(tiny, required=True, help="folder to write (reused if already complete)")
    tiny.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        from models.tiny import build_tiny_model

        folder = build_tiny_model(args.output_dir, family=args.family, size=args.size, seed=args.seed)
    except (UsageError, ValueError, OSError) as error:
        return report_error(error)
    print(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
