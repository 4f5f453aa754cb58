"""The error of bag reading."""

__all__ = ['BagError']


class BagError(ValueError):
    """A bag, topic or field that cannot be read as asked; the message names which."""
