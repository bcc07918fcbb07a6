"""Numerical verification of a design: every check with its value, threshold and verdict."""

from .checks import Check, Verification, verify

__all__ = ["Check", "Verification", "verify"]
