"""`python -m data_gen --domain chess|shell --output-dir DIR [...]`, `python -m data_gen verify DIR` and
`python -m data_gen export DIR --output-dir OUT` (the hub layout)."""

from __future__ import annotations

import argparse
import sys

from common.cli import ArgumentParser, UsageError, add_output_dir, report_error
from data_gen.errors import DataGenError


def _start_ply(text: str):
    if text == "random":
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected 'random' or a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def _generate_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m data_gen", description="Generate a MET-Bench dataset (train/validation/test).")
    p.add_argument("--domain", required=True, help="chess or shell")
    add_output_dir(p, required=True, help="output folder (written atomically)")
    p.add_argument("--train", type=int, help="rows in train (default: the published size)")
    p.add_argument("--validation", type=int, help="rows in validation (default: the published size)")
    p.add_argument("--test", type=int, help="rows in test (default: the published size)")
    p.add_argument("--num-actions", type=int, default=10, help="actions per trajectory, 1-100 (default 10)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--images", default="lazy", help="lazy (rendered on access, default) or embed (stored PNGs)")
    p.add_argument("--image-size", type=int, default=448, help="image side in pixels (default 448)")
    p.add_argument("--pgn", help="chess games file: .pgn, .pgn.bz2, .pgn.gz or .pgn.zst (default: built-in games)")
    p.add_argument("--start-ply", type=_start_ply, default=0,
                   help="ply of the game where trajectories start: a number, or 'random' (default 0)")
    p.add_argument("--num-proc", type=int, help="worker processes (default: automatic; never changes the data)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    return p


def _verify_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m data_gen verify", description="Re-check a dataset folder (ours or official).")
    p.add_argument("path")
    p.add_argument("--domain", help="chess or shell (default: from the folder)")
    p.add_argument("--no-images", action="store_true", help="skip decoding/rendering the images")
    p.add_argument("--num-actions", type=int, default=10,
                   help="prefix length whose fingerprints train and test must not share (default 10, the "
                        "evaluation's default)")
    return p


def _export_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m data_gen export",
                       description="Write a data_gen folder in the hub layout (full/{split}-*.parquet, PNG image_actions).")
    p.add_argument("path", help="a folder written by python -m data_gen")
    add_output_dir(p, required=True, help="output folder (written atomically)")
    p.add_argument("--rows-per-shard", type=int, help="rows per parquet file (default: about 20,000 images each)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    return p


def _export(argv: list[str]) -> int:
    from data_gen.export import export_dataset

    args = _export_parser().parse_args(argv)
    summary = export_dataset(args.path, args.output_dir, overwrite=args.overwrite, rows_per_shard=args.rows_per_shard)
    rows = ", ".join(f"{s} {n} ({len(summary['shards'][s])} shards)" for s, n in summary["rows"].items())
    print(f"wrote {summary['domain']} dataset to {summary['out']} in the hub layout (config full): {rows}")
    return 0


def _print_summary(summary: dict) -> None:
    rows = ", ".join(f"{s} {n}" for s, n in summary["rows"].items())
    unique = ", ".join(f"{s} {n}" for s, n in summary["unique_prefixes"].items())
    print(f"wrote {summary['domain']} dataset to {summary['out']} ({summary['source']}, "
          f"{summary['num_actions']} actions, {summary['seconds']} s)")
    print(f"rows: {rows}")
    print(f"unique prefixes: {unique}; duplicates skipped: {summary['duplicates_skipped']}")
    if "pgn_games" in summary:
        g = summary["pgn_games"]
        print(f"pgn games read: {g['read']}; skipped malformed: {g['malformed']}; skipped too short: {g['too_short']}")
    for name, value in summary["baseline_test"].items():
        print(f"test baseline {name}: {100 * value:.1f}%")
    print(f"content hash: {summary['content_hash']}")


def _verify(argv: list[str]) -> int:
    from data_gen.verify import verify_dataset

    args = _verify_parser().parse_args(argv)
    report = verify_dataset(args.path, domain=args.domain, images=not args.no_images, num_actions=args.num_actions)
    for split, n in report["rows"].items():
        print(f"{split}: {n} rows ok")
    shared, length = report["shared_with_train"], report["num_actions"]
    if shared is None:
        print("train/test overlap: not checked (the folder lacks a train or a test split)")
    elif shared:
        for item in shared[:5]:
            print(f"test row {item['test_row']} ({item['example_id']}) and train row {item['train_row']} "
                  f"({item['train_example_id']}) share fingerprint {item['fingerprint']}", file=sys.stderr)
        print(f"error: {len(shared)} test rows share their {length}-action prefix with a train row "
              f"(fingerprints as in selection.json)", file=sys.stderr)
        return 1
    else:
        print(f"train/test overlap: no {length}-action prefix shared")
    print(f"verified {report['domain']} dataset {args.path}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        if argv[:1] == ["verify"]:
            return _verify(argv[1:])
        if argv[:1] == ["export"]:
            return _export(argv[1:])
        args = _generate_parser().parse_args(argv)
        from data_gen.generate import generate_dataset

        summary = generate_dataset(
            args.domain, args.output_dir, train=args.train, validation=args.validation, test=args.test,
            num_actions=args.num_actions, seed=args.seed, images=args.images, image_size=args.image_size,
            pgn=args.pgn, start_ply=args.start_ply, num_proc=args.num_proc, overwrite=args.overwrite,
        )
    except (DataGenError, UsageError) as error:
        return report_error(error)
    except KeyboardInterrupt:
        print("error: interrupted; nothing was written", file=sys.stderr)
        return 130
    _print_summary(summary)
    return 0
