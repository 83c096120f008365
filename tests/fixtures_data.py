"""Session-wide datasets shared by the test suite (built once per session)."""
