"""Session-wide datasets shared by the test suite (built once per session)."""

import pytest

from data_gen.generate import generate_dataset


@pytest.fixture(scope="session")
def shell_dataset_dir(tmp_path_factory):
    """A small lazy-image shell dataset folder (40/10/20 rows, 10 actions, 112 px images)."""
    out = tmp_path_factory.mktemp("data") / "shell"
    generate_dataset("shell", out, train=40, validation=10, test=20, num_actions=10, seed=0,
                     images="lazy", image_size=112, num_proc=1)
    return out


@pytest.fixture(scope="session")
def chess_dataset_dir(tmp_path_factory):
    """A small lazy-image chess dataset folder (40/10/20 rows, 10 actions, 112 px images)."""
    out = tmp_path_factory.mktemp("data") / "chess"
    generate_dataset("chess", out, train=40, validation=10, test=20, num_actions=10, seed=0,
                     images="lazy", image_size=112, num_proc=1)
    return out
