"""`python -m models tiny --family gemma3 --size test --out DIR`: build a tiny offline VLM."""

from __future__ import annotations

import argparse
import sys

from models.tiny import FAMILIES, SIZES


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not the usage text
        print(f"error: {message}", file=sys.stderr)
        sys.exit(2)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m models", description="Model utilities.")
    commands = parser.add_subparsers(dest="command", required=True)
    tiny = commands.add_parser("tiny", help="build a tiny random-weight VLM of a real family")
    tiny.add_argument("--family", choices=FAMILIES, default="gemma3")
    tiny.add_argument("--size", choices=SIZES, default="test")
    tiny.add_argument("--out", required=True, help="folder to write (reused if already complete)")
    tiny.add_argument("--seed", type=int, default=0)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from models.tiny import build_tiny_model

    try:
        folder = build_tiny_model(args.out, family=args.family, size=args.size, seed=args.seed)
    except (ValueError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(folder)
    return 0


if __name__ == "__main__":
    sys.exit(main())
