"""Placeholder: the command module is filled in by its issue."""

from pathfollow.cli._app import app  # noqa: F401
