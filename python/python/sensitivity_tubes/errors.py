"""The exceptions of ``sensitivity_tubes``.

Every error the core reports is an :class:`Error`. Bad input (a non-finite number, a limit
below zero, a URDF the planner cannot use, an unknown name) is an :class:`InvalidInputError`,
which is also a :class:`ValueError`; a rollout whose simulation diverged is a
:class:`DivergedError`. A missing file raises :class:`UrdfNotFoundError`, also a
:class:`FileNotFoundError`. The messages are the core's.
"""

from __future__ import annotations

__all__ = ["Error", "InvalidInputError", "DivergedError", "UrdfNotFoundError"]


class Error(Exception):
    """The base class of every error of the package."""


class InvalidInputError(Error, ValueError):
    """Bad input: the message names the argument, its unit and what it must be."""


class DivergedError(Error):
    """A simulation diverged (a non-finite state): the problem is numerically out of range."""


class UrdfNotFoundError(Error, FileNotFoundError):
    """The URDF file could not be read."""
