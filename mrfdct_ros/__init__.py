"""Data-driven modelling and control of a two-speed MR-fluid dual-clutch transmission."""

__version__ = '0.1.0'
