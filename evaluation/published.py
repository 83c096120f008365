"""The paper's published MET-Bench numbers (percent, ± 95% half-width) for models this project can also run.

Sources: Tables 6.4 (chess per-square), 6.5 (chess exact / changed / legal), 6.6 (shell), 6.7 (perception and
cascaded) and 6.9 (Gemma 3 base models); all with 10 actions and the official 500-example selection.
"""

from __future__ import annotations

import re

NUM_ACTIONS = 10
CHESS_STRONG = ("exact_match", "changed_square_accuracy", "legal_board_rate")


def _chess(accuracy, strong=None):
    entry = {"accuracy": accuracy}
    if strong:
        entry.update(zip(CHESS_STRONG, strong))
    return entry


# PUBLISHED[model][(domain, style, modality)] = {metric: (percent, half_width)}
PUBLISHED: dict[str, dict[tuple, dict]] = {
    "GPT-4o": {
        ("chess", "zero-shot", "text"): _chess((91.6, 0.3), [(2.0, 1.3), (81.7, 0.8), (58.6, 4.3)]),
        ("chess", "zero-shot", "image"): _chess((76.0, 0.5), [(0.0, 0.4), (14.1, 0.8), (95.4, 1.9)]),
        ("chess", "few-shot", "text"): _chess((94.3, 0.2), [(3.2, 1.6), (89.7, 0.7), (83.6, 3.2)]),
        ("chess", "few-shot", "image"): _chess((77.6, 0.5), [(0.2, 0.5), (33.5, 1.0), (99.6, 0.7)]),
        ("chess", "chain-of-thought", "text"): _chess((94.2, 0.3), [(7.8, 2.4), (87.0, 0.7), (85.0, 3.1)]),
        ("chess", "chain-of-thought", "image"): _chess((83.4, 0.4), [(2.0, 1.3), (61.4, 1.1), (82.4, 3.3)]),
        ("chess", "cascaded", "image"): {"accuracy": (92.8, 0.3), "perception_accuracy": (92.9, 0.7)},
        ("shell", "zero-shot", "text"): {"accuracy": (33.0, 4.1)},
        ("shell", "zero-shot", "image"): {"accuracy": (32.2, 4.1)},
        ("shell", "few-shot", "text"): {"accuracy": (33.6, 4.1)},
        ("shell", "few-shot", "image"): {"accuracy": (32.0, 4.1)},
        ("shell", "chain-of-thought", "text"): {"accuracy": (98.2, 1.2)},
        ("shell", "chain-of-thought", "image"): {"accuracy": (36.6, 4.2)},
        ("shell", "cascaded", "image"): {"accuracy": (98.2, 1.2), "perception_accuracy": (100.0, 0.1)},
    },
    "GPT-4o-mini": {
        ("chess", "zero-shot", "text"): _chess((75.6, 0.5), [(0.0, 0.4), (25.2, 0.9), (24.2, 3.7)]),
        ("chess", "zero-shot", "image"): _chess((55.3, 0.5), [(0.0, 0.4), (33.9, 1.0), (21.8, 3.6)]),
        ("chess", "few-shot", "text"): _chess((74.5, 0.5), [(0.2, 0.5), (47.1, 1.1), (58.6, 4.3)]),
        ("chess", "few-shot", "image"): _chess((74.2, 0.5), [(0.0, 0.4), (5.6, 0.5), (63.0, 4.2)]),
        ("chess", "chain-of-thought", "text"): _chess((67.0, 0.5), [(0.0, 0.4), (11.3, 0.7), (5.0, 1.9)]),
        ("chess", "chain-of-thought", "image"): _chess((41.8, 0.5), [(0.0, 0.4), (18.2, 0.8), (11.6, 2.8)]),
        ("chess", "cascaded", "image"): {"accuracy": (64.3, 0.5), "perception_accuracy": (44.7, 1.4)},
        ("shell", "zero-shot", "text"): {"accuracy": (33.6, 4.1)},
        ("shell", "zero-shot", "image"): {"accuracy": (32.4, 4.1)},
        ("shell", "few-shot", "text"): {"accuracy": (34.8, 4.2)},
        ("shell", "few-shot", "image"): {"accuracy": (32.2, 4.1)},
        ("shell", "chain-of-thought", "text"): {"accuracy": (66.2, 4.1)},
        ("shell", "chain-of-thought", "image"): {"accuracy": (33.8, 4.1)},
        ("shell", "cascaded", "image"): {"accuracy": (68.8, 4.0), "perception_accuracy": (100.0, 0.1)},
    },
    "Gemma 3 27B IT": {
        ("chess", "chain-of-thought", "text"): {"accuracy": (53.7, 0.6)},
        ("chess", "chain-of-thought", "image"): {"accuracy": (48.6, 0.6)},
        ("chess", "cascaded", "image"): {"accuracy": (52.8, 0.6), "perception_accuracy": (71.3, 1.3)},
        ("shell", "chain-of-thought", "text"): {"accuracy": (56.8, 4.3)},
        ("shell", "chain-of-thought", "image"): {"accuracy": (30.4, 4.0)},
        ("shell", "cascaded", "image"): {"accuracy": (58.4, 4.3), "perception_accuracy": (100.0, 0.1)},
    },
    "Gemma 3 4B IT": {  # Table 6.9, base model
        ("chess", "chain-of-thought", "text"): {"accuracy": (45.4, 0.6)},
        ("chess", "chain-of-thought", "image"): {"accuracy": (35.9, 0.5)},
        ("shell", "chain-of-thought", "text"): {"accuracy": (37.6, 4.2)},
        ("shell", "chain-of-thought", "image"): {"accuracy": (32.8, 4.1)},
    },
}

# Published baselines (Tables 6.4 to 6.6).
PUBLISHED_BASELINES = {
    ("chess", "text"): {"accuracy": (74.9, 0.5), "exact_match": (0.0, 0.0), "changed_square_accuracy": (0.0, 0.0),
                        "legal_board_rate": (100.0, 0.0)},
    ("chess", "image"): {"accuracy": (74.9, 0.5), "exact_match": (0.0, 0.0), "changed_square_accuracy": (0.0, 0.0),
                         "legal_board_rate": (100.0, 0.0)},
    ("shell", "text"): {"accuracy": (33.3, None)},
    ("shell", "image"): {"accuracy": (33.3, None)},
}

# Model ids or folder names -> the paper's model name; longest pattern first (gpt-4o-mini before gpt-4o).
_MODEL_PATTERNS = (
    (re.compile(r"^gpt-4o-mini(-\d{4}-\d{2}-\d{2})?$"), "GPT-4o-mini"),
    (re.compile(r"^gpt-4o(-\d{4}-\d{2}-\d{2})?$"), "GPT-4o"),
    (re.compile(r"^gemma-3-27b-it$"), "Gemma 3 27B IT"),
    (re.compile(r"^gemma-3-4b-it$"), "Gemma 3 4B IT"),
)


def published_model_name(model: str) -> str | None:
    """The paper's name for `model` (an id like google/gemma-3-4b-it, a folder of it, or an API model name)."""
    name = str(model).rstrip("/").lower()
    base = name.rsplit("/", 1)[-1]
    for pattern, published in _MODEL_PATTERNS:
        if pattern.search(base):
            return published
    return None


def published_entry(model_name: str | None, domain: str, style: str, modality: str, num_actions: int) -> dict | None:
    if model_name is None or num_actions != NUM_ACTIONS:
        return None
    return PUBLISHED.get(model_name, {}).get((domain, style, modality))
