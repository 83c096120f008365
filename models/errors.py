"""Errors the model package raises with a one-line message meant for the user."""


class ModelNotAvailableError(RuntimeError):
    """The model can be found neither locally nor on the hub (offline, unknown id, gated, incomplete folder)."""
