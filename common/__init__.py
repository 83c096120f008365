"""Helpers every layer may import: the project's constants, atomic file writes, one-line CLI errors, run provenance.

Pure Python: nothing here imports torch or a model library at import time. Of the project's own packages only
`rewards` (a leaf) is imported, for the domains it scores.
"""
