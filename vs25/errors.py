"""Errors the library raises: all are ValueError, with a sentence a student understands."""

from __future__ import annotations


class InputError(ValueError):
    """A value given by the user (scenario key, argument) is out of its valid range."""


class DegenerateInput(ValueError):
    """The measured points do not determine the quantity asked for (too few, collinear...)."""


class SingularLaw(ValueError):
    """The control law's matrix cannot be inverted at this configuration."""
