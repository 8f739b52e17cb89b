"""The bundled specs and column bindings, shipped as package data (`gaitspec.specs`)."""

from importlib import resources
from pathlib import Path


def bundled(name: str) -> Path:
    """Path of a bundled file, such as `carry_assist.yaml` or `bindings/gaitprint.yaml`."""
    return Path(str(resources.files(__name__).joinpath(name)))
