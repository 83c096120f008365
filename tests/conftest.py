# Shared fixtures live in one module per area so that each can grow on its own.
pytest_plugins = ["tests.fixtures_data", "tests.fixtures_models"]
