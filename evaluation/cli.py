"""`python -m evaluation run|rescore|report|represent`: the MET-Bench settings on a local model or an OpenAI-compatible
server, and the text-vs-image representation analysis of a local model."""

from __future__ import annotations

import argparse
import sys

from common.cli import ArgumentParser, UsageError, add_output_dir, report_error
from common.constants import DOMAINS, MODALITIES
from data_gen.prompts import STYLES
from evaluation.settings import DEFAULT_MAX_NEW_TOKENS, DEFAULT_STYLES, expand_settings

DEFAULT_OPENAI_URL = "https://api.openai.com/v1"


def _seed(value: str) -> int | None:
    if value.lower() == "none":
        return None
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer or 'none': {value!r}") from None


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m evaluation", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    run = commands.add_parser("run", help="run the benchmark settings on a model")
    run.add_argument("--model", required=True, help="local folder or hub id (hf), or the served model name (openai)")
    add_output_dir(run, required=True, help="run folder")
    run.add_argument("--label", help="the model's name in the report (default: --model)")
    run.add_argument("--data", nargs="+", help="data_gen folders (one per domain, or a folder holding chess/ and "
                     "shell/); default: the official MET-Bench data")
    run.add_argument("--split", default="test")
    run.add_argument("--domains", nargs="+", choices=DOMAINS, default=list(DOMAINS))
    run.add_argument("--modalities", nargs="+", choices=MODALITIES, default=["text", "image"])
    run.add_argument("--image-fraction", nargs="+", type=float, default=[], dest="image_fractions",
                     help="image fractions of the mixed modality (default 0.5)")
    run.add_argument("--prompt", nargs="+", choices=STYLES, default=list(DEFAULT_STYLES), dest="styles",
                     help=f"prompt styles (default {' '.join(DEFAULT_STYLES)}, the MET-Bench evaluator's)")
    run.add_argument("--num-actions", nargs="+", type=int, default=[10], dest="lengths")
    run.add_argument("--limit", type=int, default=500, help="examples per setting (official selection rule)")
    run.add_argument("--resume", action="store_true", help="reuse finished responses, retry failed ones")
    run.add_argument("--backend", choices=("hf", "openai"), default="hf")
    run.add_argument("--base-url", help=f"OpenAI-compatible server (default {DEFAULT_OPENAI_URL})")
    run.add_argument("--api-key-env", default="OPENAI_API_KEY", help="environment variable holding the API key")
    run.add_argument("--batch-size", type=int, default=16)
    run.add_argument("--max-new-tokens", type=int, default=DEFAULT_MAX_NEW_TOKENS,
                     help=f"new tokens per response (default {DEFAULT_MAX_NEW_TOKENS}, the MET-Bench evaluator's)")
    run.add_argument("--concurrency", type=int, default=8, help="parallel requests (openai backend)")
    run.add_argument("--request-seed", type=_seed, default=0,
                     help="seed sent with each request (openai backend; 'none' for a server that refuses the field)")
    run.add_argument("--dtype", default="auto", help="model dtype for the hf backend")
    run.add_argument("--revision", help="hub revision (branch, tag or commit) of --model for the hf backend")
    run.add_argument("--trust-remote-code", action="store_true",
                     help="run the model repository's own code (hf backend; only for a model you trust)")
    run.add_argument("--few-shot-seed", type=int, default=0)
    run.add_argument("--no-progress", action="store_true")

    rescore = commands.add_parser("rescore", help="score a saved run again (no model needed)")
    rescore.add_argument("dir")
    report = commands.add_parser("report", help="write report.md and the plots of a run again")
    report.add_argument("dir")

    from evaluation.represent import add_parser as add_represent_parser

    add_represent_parser(commands)
    return parser


def build_config(args: argparse.Namespace) -> dict:
    if args.limit < 1:
        raise UsageError("--limit must be at least 1")
    if any(length < 0 for length in args.lengths):
        raise UsageError("--num-actions must be >= 0")
    if any(not 0.0 <= f <= 1.0 for f in args.image_fractions):
        raise UsageError("--image-fraction values must lie in [0, 1]")
    if args.image_fractions and "mixed" not in args.modalities:
        raise UsageError("--image-fraction applies to the mixed modality; add --modalities mixed")
    for name in ("batch_size", "concurrency"):
        if getattr(args, name) < 1:
            raise UsageError(f"--{name.replace('_', '-')} must be at least 1")
    if args.max_new_tokens < 1:
        raise UsageError("--max-new-tokens must be at least 1")
    lengths = list(dict.fromkeys(args.lengths))
    styles = list(dict.fromkeys(args.styles))
    settings = expand_settings(
        list(dict.fromkeys(args.domains)), list(dict.fromkeys(args.modalities)),
        list(dict.fromkeys(args.image_fractions)), styles, lengths, max_new_tokens=args.max_new_tokens,
    )
    if not settings:
        raise UsageError("no setting left: fen-trace is chess-only")
    if args.backend != "hf" and (args.revision or args.trust_remote_code):
        flag = "--revision" if args.revision else "--trust-remote-code"
        raise UsageError(f"{flag} applies to the hf backend (the server loads the model itself)")
    base_url = args.base_url or (DEFAULT_OPENAI_URL if args.backend == "openai" else None)
    return {
        "model": args.model,
        "label": args.label,
        "output": args.output_dir,
        "data": [str(path) for path in args.data] if args.data else None,
        "split": args.split,
        "limit": args.limit,
        "backend": args.backend,
        "base_url": base_url,
        "api_key_env": args.api_key_env,
        "batch_size": args.batch_size,
        "max_new_tokens": args.max_new_tokens,
        "concurrency": args.concurrency,
        "request_seed": args.request_seed,
        "dtype": args.dtype,
        "revision": args.revision,
        "trust_remote_code": args.trust_remote_code,
        "few_shot_seed": args.few_shot_seed,
        "progress": not args.no_progress,
        "settings": {key: setting.to_dict() for key, setting in settings.items()},
    }


def main(argv: list[str] | None = None) -> int:
    from common.allocator import keep_freed_memory
    from evaluation import runner
    from evaluation.represent import RepresentError
    from evaluation.responses import ResponseFileError

    keep_freed_memory()
    try:
        args = build_parser().parse_args(argv)
        if args.command == "run":
            summary = runner.run(build_config(args), resume=args.resume)
            failed = sum(entry.get("errors", 0) for key, entry in summary.items() if key != "baselines")
            print(f"wrote {args.output_dir}/summary.json and report.md")
            if failed:
                print(f"error: {failed} examples failed; run again with --resume to retry them", file=sys.stderr)
                return 1
        elif args.command == "represent":
            from evaluation.represent import run as represent

            document = represent(args)
            print(f"wrote {args.output_dir}/representations.json ({document['count']} trajectories, "
                  f"{len(document['layers'])} layers, {document['seconds']:.0f} s)")
        elif args.command == "rescore":
            runner.rescore(args.dir)
            print(f"rescored {args.dir}")
        else:
            runner.report(args.dir)
            print(f"wrote {args.dir}/report.md")
    except (UsageError, runner.EvaluationError, ResponseFileError, RepresentError) as error:
        return report_error(error)
    return 0
