"""The one exception type identification raises for data or settings it refuses."""

__all__ = ['IdentificationError']


class IdentificationError(ValueError):
    """Data or settings that identification refuses; the message names what and where."""
