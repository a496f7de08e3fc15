"""The one error type of the importers: a message a user can act on (the CLI exits with code 2)."""

from __future__ import annotations


class ImportWeightsError(ValueError):
    """Wrong arch, unreadable file, missing layer, shape mismatch, unsupported layer …"""
