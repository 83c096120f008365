"""Synthetic step-by-step answers (the assistant turn of an SFT example), checked by the rewards.

Formats, one line per step, joined with "\\n" (the reward parsers and tokenizer tests rely on them):
- shell `track`:                  `Start: ball under shell {s0}`, `Move {i}: ball under shell {s_i}`, ...
- shell `transcribe-then-track`:  `Start: ball under shell {s0}`, `Move {i}: {action}, ball under shell {s_i}`, ...
- chess `track`:                  `BOARD_AFTER_MOVE_{i}: {placement of states[i]}`, ...
- chess `transcribe-then-track`:  `MOVE_{i}: {uci}, BOARD_AFTER_MOVE_{i}: {placement}`, ...
- chess `update`:                 `{uci} {piece}: {rank} {old rank} -> {new rank}[, {rank} {old} -> {new}]`, ...
- shell `update`:                 `Start: ball under shell {s0}`, `{action}: ball {s_(i-1)} -> {s_i}`, ...
- shell `numbered-update`:        `Start: ball under shell {s0}`,
                                  `Move {i}: image {i}: green shells are {x} and {y}, so {x} swap {y} with ball {s_(i-1)} -> {s_i}`
- shell `numbered-update-brief`:  as `numbered-update` without `green shells are`: `Move {i}: image {i}: {x} and {y}, so ...`
- shell `numbered-update-restated`: `Move {i}: ball under shell {s_(i-1)}; image {i}: green shells are ... -> {s_i}, ball under shell {s_i}`
- `final-only`:                   no steps.
Every answer ends with the line `FINAL ANSWER: {final_state}` (chess: the full FEN).
"""

from __future__ import annotations

DEMO_STYLES = ("track", "transcribe-then-track", "update", "numbered-update", "numbered-update-brief",
               "numbered-update-restated", "final-only")
DEFAULT_DEMO_STYLE = "transcribe-then-track"
REWARD_FOR_DOMAIN = {"chess": "chess_per_square", "shell": "shell_binary"}


class DemonstrationError(ValueError):
    """A row that cannot become a demonstration scoring 1.0."""


# Styles written for one domain only; the others write both.
STYLE_DOMAINS = {"numbered-update": ("shell",), "numbered-update-brief": ("shell",),
                 "numbered-update-restated": ("shell",)}


def _steps(row: dict, domain: str, style: str) -> list[str]:
    actions, states = row["actions"], row["states"]
    if style == "final-only":
        return []
    transcribe = style == "transcribe-then-track"
    if domain == "shell" and (style == "update" or style.startswith("numbered-update")):
        # Each step restates the position it updates: the new position is then predicted right after the old one,
        # where a small model has it at hand. Elsewhere the old position and the swap each say nothing about the
        # new one on their own (only together), and such a model sits at chance for hundreds of steps. A
        # numbered step says which action it reads, which a model needs when the steps are not as long as the
        # prompt's actions (an image action is many tokens, a text action as many as an `update` step).
        if style == "update":
            return [f"Start: ball under shell {states[0]}"] + [
                f"{action}: ball {states[i - 1]} -> {states[i]}" for i, action in enumerate(actions, start=1)]
        # An image step reads its image (`green shells are 1 and 2`) and is as many tiny-model tokens as an image
        # action of the prompt (11 with 4 image tokens; the brief step 8, with one; the restated step 23, with
        # 16), so each step reads its image at the same distance back and one attention offset serves every
        # step: where the lengths differ, a model learns to read the actions one position after another, far
        # more slowly.
        reading = "" if style == "numbered-update-brief" else "green shells are "
        steps = []
        for i, action in enumerate(actions, start=1):
            before = f"ball under shell {states[i - 1]}; " if style == "numbered-update-restated" else ""
            after = f", ball under shell {states[i]}" if style == "numbered-update-restated" else ""
            steps.append(f"Move {i}: {before}image {i}: {reading}{action.replace(' swap ', ' and ')}, so {action} "
                         f"with ball {states[i - 1]} -> {states[i]}{after}")
        return [f"Start: ball under shell {states[0]}"] + steps
    if style == "update":
        return [_chess_update(action, str(states[i - 1]), str(states[i])) for i, action in enumerate(actions, start=1)]
    if domain == "shell":
        lines = [f"Start: ball under shell {states[0]}"]
        for i, action in enumerate(actions, start=1):
            action_text = f"{action}, " if transcribe else ""
            lines.append(f"Move {i}: {action_text}ball under shell {states[i]}")
        return lines
    lines = []
    for i, action in enumerate(actions, start=1):
        placement = str(states[i]).split(" ")[0]
        action_text = f"MOVE_{i}: {action}, " if transcribe else ""
        lines.append(f"{action_text}BOARD_AFTER_MOVE_{i}: {placement}")
    return lines


def _ranks(fen: str) -> dict[int, str]:
    """{rank number: its placement field}, rank 8 first as FEN writes them."""
    return {8 - i: rank for i, rank in enumerate(fen.split(" ")[0].split("/"))}


def _chess_update(uci: str, before: str, after: str) -> str:
    """One chess `update` step: the move, the piece it moves, and each rank it changes, old then new.

    A move changes one or two ranks (castling one, en passant the capturing pawn's two); the step restates each
    changed rank before writing it anew, so the new rank is an edit of text just written, and the final FEN
    is the start position's ranks with the latest version of each changed one.
    """
    import chess

    piece = chess.Board(before).piece_at(chess.parse_square(uci[:2]))
    old, new = _ranks(before), _ranks(after)
    start, end = int(uci[1]), int(uci[3])
    changed = [rank for rank in dict.fromkeys((start, end, *range(8, 0, -1))) if old[rank] != new[rank]]
    return f"{uci} {piece.symbol() if piece else '?'}: " + ", ".join(
        f"{rank} {old[rank]} -> {new[rank]}" for rank in changed)


def _check_row(row: dict, domain: str, mask: list[bool] | None) -> None:
    if domain not in REWARD_FOR_DOMAIN:
        raise DemonstrationError(f"unknown domain {domain!r}; expected chess or shell")
    actions, states = row["actions"], row["states"]
    if len(states) != len(actions) + 1:
        raise DemonstrationError(
            f"row {row.get('example_id')!r} has {len(states)} states for {len(actions)} actions (need one more)"
        )
    if states[-1] != row["final_state"]:
        raise DemonstrationError(f"row {row.get('example_id')!r}: final_state is not the last state (truncate first)")
    if mask is not None and len(mask) != len(actions):
        raise DemonstrationError(f"mask has {len(mask)} entries for {len(actions)} actions")


def make_demonstration(row: dict, domain: str, style: str = DEFAULT_DEMO_STYLE, mask: list[bool] | None = None) -> str:
    """The assistant text for a truncated row; raises DemonstrationError unless the rewards give it exactly 1.0.

    Text and image actions are written the same way (a text action is copied, an image action is what the model
    should read from the image), so `mask` only has to agree with the number of actions.
    """
    if style not in DEMO_STYLES:
        raise DemonstrationError(f"unknown demonstration style {style!r}; expected one of {', '.join(DEMO_STYLES)}")
    _check_row(row, domain, mask)
    if domain not in STYLE_DOMAINS.get(style, (domain,)):
        raise DemonstrationError(f"demonstration style {style!r} is for {' and '.join(STYLE_DOMAINS[style])} only")
    lines = _steps(row, domain, style) + [f"FINAL ANSWER: {row['final_state']}"]
    text = "\n".join(lines)
    check_demonstration(text, row, domain)
    return text


def check_demonstration(text: str, row: dict, domain: str) -> None:
    from rewards import REWARDS

    reward = REWARDS[REWARD_FOR_DOMAIN[domain]]
    score = reward([text], final_state=[row["final_state"]], initial_state=[row["initial_state"]])[0]
    if score != 1.0:
        raise DemonstrationError(
            f"demonstration for row {row.get('example_id')!r} scores {score} with {REWARD_FOR_DOMAIN[domain]}, not 1.0"
        )
