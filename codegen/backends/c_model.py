"""The C backend's public entry points (the generator itself is the package `backends.c`)."""

from __future__ import annotations

from .c import generate_c, write_c

__all__ = ["generate_c", "write_c"]
