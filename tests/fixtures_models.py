"""Session-wide tiny models shared by the test suite (built once per session)."""

import pytest


@pytest.fixture(scope="session")
def tiny_model_factory(tmp_path_factory):
    """`build(family="gemma3", size="test") -> Path`: a tiny VLM folder, built once per session per kind."""
    from models.tiny import build_tiny_model

    built = {}

    def build(family: str = "gemma3", size: str = "test"):
        if (family, size) not in built:
            folder = tmp_path_factory.mktemp(f"tiny-{family}-{size}") / "model"
            built[family, size] = build_tiny_model(folder, family=family, size=size)
        return built[family, size]

    return build


@pytest.fixture(scope="session")
def tiny_gemma3_dir(tiny_model_factory):
    """The test-size tiny Gemma 3 folder (about half a million parameters, 16 tokens per 112 px image)."""
    return tiny_model_factory("gemma3", "test")
