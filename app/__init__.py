"""SeaScope: a vision workstation for underwater robots (after Islam, 2021)."""

__version__ = "0.1.0"
