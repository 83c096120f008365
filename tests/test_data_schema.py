import pytest

from data_gen.schema import COLUMNS, balance_openings, select_prefixes, truncate_row


def _row(i, actions, initial=1):
    from data_gen.shell import apply_swap

    states = [initial]
    for a in actions:
        states.append(apply_swap(states[-1], a))
    return {"example_id": f"r{i}", "initial_state": initial, "actions": actions, "image_actions": list(actions),
            "states": states, "final_state": states[-1]}


def test_truncate_row_cuts_actions_images_states_and_sets_target():
    row = _row(0, ["1 swap 2", "2 swap 3", "1 swap 3"])
    short = truncate_row(row, 1)
    assert short["actions"] == ["1 swap 2"] and short["image_actions"] == ["1 swap 2"]
    assert short["states"] == [1, 2] and short["final_state"] == 2
    assert row["final_state"] == row["states"][-1] and len(row["actions"]) == 3  # original untouched
    with pytest.raises(ValueError):
        truncate_row(row, 4)


def test_select_prefixes_skips_repeated_prefixes_in_order_and_fails_when_short():
    rows = [_row(0, ["1 swap 2", "2 swap 3"]), _row(1, ["1 swap 2", "1 swap 3"]), _row(2, ["2 swap 3", "1 swap 2"])]
    picked = select_prefixes(rows, 1, limit=2)
    assert [r["example_id"] for r in picked] == ["r0", "r2"]
    assert all(len(r["actions"]) == 1 and r["final_state"] == r["states"][1] for r in picked)
    assert len(select_prefixes(rows, 2, limit=None)) == 3
    with pytest.raises(ValueError, match="only 2 unique"):
        select_prefixes(rows, 1, limit=3)


def test_balance_openings_takes_each_opening_in_turn_in_split_order():
    rows = [_row(0, ["1 swap 2"]), _row(1, ["1 swap 2"]), _row(2, ["1 swap 2"]), _row(3, ["2 swap 3"]),
            _row(4, ["1 swap 2"], initial=3), _row(5, ["2 swap 3"])]
    picked = balance_openings(rows, 5)
    # openings in order of first appearance: (1, 1 swap 2) r0 r1 r2, (1, 2 swap 3) r3 r5, (3, 1 swap 2) r4
    assert [r["example_id"] for r in picked] == ["r0", "r3", "r4", "r1", "r5"]
    assert [r["example_id"] for r in balance_openings(rows, 10)] == ["r0", "r3", "r4", "r1", "r5", "r2"]
    assert balance_openings(rows, 0) == [] and balance_openings([], 3) == []


def test_columns_are_the_metbench_schema():
    assert COLUMNS == ("example_id", "initial_state", "actions", "image_actions", "states", "final_state")


def test_prefix_fingerprint_pins_its_json():
    import hashlib

    import numpy as np

    from data_gen.schema import prefix_fingerprint

    # the exact bytes hashed: json.dumps([initial_state, actions]) with Python's default separators
    shell = prefix_fingerprint(2, ("1 swap 2", "2 swap 3"))
    assert shell == hashlib.sha256(b'[2, ["1 swap 2", "2 swap 3"]]').hexdigest()
    assert shell == "3dd7efbf3b92069f90b3722dbb47a6b6702e6db005e1238134c37e2c23244508"
    start = "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1"
    assert prefix_fingerprint(start, ["e2e4"]) == "4d6c814590d39c3f73dcaa2f369cffaf06d0092a5e1c5437f4bfb9a4520c0790"
    assert prefix_fingerprint(np.int64(2), ["1 swap 2", "2 swap 3"]) == shell
    assert prefix_fingerprint("2", ["1 swap 2", "2 swap 3"]) != shell  # the state as stored: a string is not an int
    assert prefix_fingerprint(2, ["1 swap 2"]) != shell                # the prefix, not the whole row


def test_select_prefix_rows_gives_source_rows():
    from data_gen.schema import select_prefix_rows

    rows = [_row(0, ["1 swap 2", "2 swap 3"]), _row(1, ["1 swap 2", "1 swap 3"]), _row(2, ["2 swap 3", "1 swap 2"])]
    assert [(position, row["example_id"]) for position, row in select_prefix_rows(rows, 1, limit=2)] == [
        (0, "r0"), (2, "r2")]
