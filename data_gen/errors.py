"""The one exception type for bad input: the CLI prints it as a single `error: ...` line."""


class DataGenError(ValueError):
    """Bad arguments, missing files or impossible requests (never a bug in the generator)."""


class VerificationError(DataGenError):
    """A row whose states do not follow from its actions, or whose lengths disagree."""
