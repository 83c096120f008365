"""Session-wide tiny models shared by the test suite (built once per session)."""
