"""The built-in scenarios: the `*.toml` files shipped in this package (and their maps)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from taiphero.core.errors import InputError, did_you_mean


def names() -> list[str]:
    """The built-in scenario names (stems of the packaged `*.toml` files), sorted."""
    return sorted(
        entry.name[: -len(".toml")]
        for entry in files(__package__).iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    )


def path(name: str) -> Path:
    """The TOML file of the built-in scenario `name`; InputError for an unknown name."""
    known = names()
    if name not in known:
        listing = ", ".join(known) if known else "none"
        raise InputError(
            None,
            "scenario",
            f'unknown scenario "{name}"{did_you_mean(name, known)}; built-in: {listing}',
        )
    return Path(str(files(__package__) / f"{name}.toml"))
