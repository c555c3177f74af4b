"""The product's version, as installed (one place, cheap to import)."""

from __future__ import annotations


def product_version() -> str:
    """The installed package's version (``pyproject.toml``)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("stickslip")
    except PackageNotFoundError:
        return "unknown (not installed)"
