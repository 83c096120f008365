import pytest

from data_gen.schema import COLUMNS, select_prefixes, truncate_row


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


def test_columns_are_the_metbench_schema():
    assert COLUMNS == ("example_id", "initial_state", "actions", "image_actions", "states", "final_state")
