"""Re-checks rows: every state follows from the previous one and its action, lengths agree, images decode."""

from __future__ import annotations

from typing import Iterable

from data_gen.chess_games import play_uci, replay, start_board
from data_gen.errors import VerificationError
from data_gen.shell import apply_swap


def verify_row(row: dict, domain: str) -> None:
    """Raise VerificationError (naming the row) unless the row is a correct trajectory."""
    rid = row.get("example_id")
    actions, states = list(row["actions"]), list(row["states"])
    if len(states) != len(actions) + 1:
        raise VerificationError(f"row {rid}: {len(actions)} actions but {len(states)} states")
    if states[0] != row["initial_state"] or states[-1] != row["final_state"]:
        raise VerificationError(f"row {rid}: initial_state/final_state disagree with states")
    images = row.get("image_actions")
    if images is not None and len(images) != len(actions):
        raise VerificationError(f"row {rid}: {len(actions)} actions but {len(images)} images")
    if domain == "chess":
        try:
            expected = replay(row["initial_state"], actions)
        except ValueError as exc:
            raise VerificationError(f"row {rid}: {exc}") from None
        for i, (got, want) in enumerate(zip(states, expected)):
            if got != want:
                raise VerificationError(f"row {rid}: state {i} is {got!r}, replay gives {want!r}")
    else:
        if states[0] not in (1, 2, 3):
            raise VerificationError(f"row {rid}: initial state {states[0]!r} is not a shell 1-3")
        for i, action in enumerate(actions):
            try:
                want = apply_swap(states[i], action)
            except ValueError as exc:
                raise VerificationError(f"row {rid}: {exc}") from None
            if states[i + 1] != want:
                raise VerificationError(f"row {rid}: state {i + 1} is {states[i + 1]!r}, swap rule gives {want!r}")


def check_generated(item: tuple, domain: str, rid: str) -> None:
    """The check generation runs on each (initial_state, actions, states) before writing, cheaper than verify_row.

    Chess: one replay with python-chess (every move legal in turn), each state's side to move and move
    counters, and the final FEN exactly. The states come from python-chess's own FEN of the generating
    board, so this catches misaligned or wrong trajectories without a second FEN per ply.
    """
    initial, actions, states = item
    if domain != "chess":
        verify_row({"example_id": rid, "initial_state": initial, "actions": actions, "states": states,
                    "final_state": states[-1]}, domain)
        return
    if len(states) != len(actions) + 1 or states[0] != initial:
        raise VerificationError(f"row {rid}: {len(actions)} actions, {len(states)} states, initial state mismatch")
    try:
        board = play_uci(start_board(initial), actions, on_push=lambda i, b: _check_counters(rid, i, b, states[i + 1]))
    except VerificationError:
        raise
    except ValueError as exc:  # an illegal or malformed move, or a bad initial FEN
        raise VerificationError(f"row {rid}: {exc}") from None
    if board.fen() != states[-1]:
        raise VerificationError(f"row {rid}: final state is {states[-1]!r}, replay gives {board.fen()!r}")


def _check_counters(rid: str, i: int, board, state: str) -> None:
    fields = state.split(" ")
    if len(fields) != 6 or fields[1] != ("w" if board.turn else "b") or fields[4] != str(board.halfmove_clock) \
            or fields[5] != str(board.fullmove_number):
        raise VerificationError(f"row {rid}: state {i + 1} {state!r} does not follow action {i}")


def verify_images(row: dict) -> None:
    """Decode every image of the row (PIL images from the loader, or still-encoded dicts)."""
    import io

    from PIL import Image

    for i, image in enumerate(row.get("image_actions") or []):
        try:
            if isinstance(image, dict):
                image = Image.open(io.BytesIO(image["bytes"]))
            image.load()
        except Exception as exc:  # any decoder failure is a broken dataset
            raise VerificationError(f"row {row.get('example_id')}: image {i} does not decode ({exc})") from None


def verify_rows(rows: Iterable[dict], domain: str, images: bool = False) -> int:
    """Verify rows in order; returns how many were checked."""
    count = 0
    for row in rows:
        verify_row(row, domain)
        if images:
            verify_images(row)
        count += 1
    return count


def _prefix_fingerprints(ds, num_actions: int):
    """(row number, example_id, fingerprint of the first num_actions actions) per row, images never decoded."""
    from data_gen.schema import prefix_fingerprint

    text = ds.with_format(None).select_columns(["example_id", "initial_state", "actions"])
    for position, row in enumerate(text):
        yield position, row["example_id"], prefix_fingerprint(row["initial_state"], list(row["actions"])[:num_actions])


def shared_prefixes(train, test, num_actions: int) -> list[dict]:
    """Test rows whose first `num_actions` actions (all of a shorter row's) and initial state, as fingerprinted in
    an evaluation's selection.json, are those of some train row: a model trained on train has seen them."""
    seen = {}
    for position, example_id, fingerprint in _prefix_fingerprints(train, num_actions):
        seen.setdefault(fingerprint, (position, example_id))
    shared = []
    for position, example_id, fingerprint in _prefix_fingerprints(test, num_actions):
        if fingerprint in seen:
            train_row, train_id = seen[fingerprint]
            shared.append({"fingerprint": fingerprint, "test_row": position, "example_id": example_id,
                           "train_row": train_row, "train_example_id": train_id})
    return shared


def verify_dataset(path: str, domain: str | None = None, images: bool = True, num_actions: int = 10) -> dict:
    """Verify every split of a folder (ours, or a local copy of the official layout); returns row counts and the
    test rows whose `num_actions`-action prefix a train row shares (`shared_with_train`, None without both splits).

    The default of 10 actions is the evaluation's default length; prefixes of that length are what a selection
    manifest fingerprints, and a shared shorter prefix is a leak even when the whole trajectories differ.
    """
    from pathlib import Path

    from data_gen.errors import DataGenError
    from data_gen.loader import _is_our_folder, check_dataset_folder, infer_domain, load_dataset_dict, read_metadata
    from data_gen.schema import SPLITS, check_domain

    check_dataset_folder(path)
    if not isinstance(num_actions, int) or num_actions < 0:
        raise DataGenError(f"--num-actions must be a whole number >= 0, got {num_actions!r}")
    if _is_our_folder(path):
        domain = domain or (read_metadata(path) or {}).get("domain")
        splits = load_dataset_dict(path, images=images)
        domain = domain or infer_domain(next(iter(splits.values())))
    else:
        from data_gen.loader import load_split
        from data_gen.official import load_official

        if domain is None:
            domain = infer_domain(load_official("chess", split="test", path=path))
        shards = Path(path) / "full"
        # a local hub layout holds the splits it has shards of (an export leaves out empty splits)
        present = [s for s in SPLITS if not shards.is_dir() or any(shards.glob(f"{s}-*.parquet"))]
        splits = {s: load_split(domain, path=path, split=s, images=images) for s in present}
    check_domain(domain)
    counts = {}
    for split, ds in splits.items():
        rows = ds if images else ds.with_format(None)
        counts[split] = verify_rows(rows, domain, images=images)
    shared = None
    if "train" in splits and "test" in splits:
        shared = shared_prefixes(splits["train"], splits["test"], num_actions)
    return {"domain": domain, "rows": counts, "num_actions": num_actions, "shared_with_train": shared}
