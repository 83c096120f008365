"""Synthetic step-by-step answers (the assistant turn of an SFT example), checked by the rewards.

Formats, one line per step, joined with "\\n" (the reward parsers and tokenizer tests rely on them):
- shell `track`:                  `Start: ball under shell {s0}`, `Move {i}: ball under shell {s_i}`, ...
- shell `transcribe-then-track`:  `Start: ball under shell {s0}`, `Move {i}: {action}, ball under shell {s_i}`, ...
- chess `track`:                  `BOARD_AFTER_MOVE_{i}: {placement of states[i]}`, ...
- chess `transcribe-then-track`:  `MOVE_{i}: {uci}, BOARD_AFTER_MOVE_{i}: {placement}`, ...
- `final-only`:                   no steps.
Every answer ends with the line `FINAL ANSWER: {final_state}` (chess: the full FEN).
"""

from __future__ import annotations

DEMO_STYLES = ("track", "transcribe-then-track", "final-only")
DEFAULT_DEMO_STYLE = "transcribe-then-track"
REWARD_FOR_DOMAIN = {"chess": "chess_per_square", "shell": "shell_binary"}


class DemonstrationError(ValueError):
    """A row that cannot become a demonstration scoring 1.0."""


def _steps(row: dict, domain: str, style: str) -> list[str]:
    actions, states = row["actions"], row["states"]
    if style == "final-only":
        return []
    transcribe = style == "transcribe-then-track"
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
