"""The installed distribution's version, :data:`flexarm.__version__` (pyproject.toml is its one source)."""


def _version() -> str:
    """The installed distribution's version (pyproject.toml is its one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("flexarm")
    except PackageNotFoundError:  # a source tree that is not installed
        return "0+unknown"


__version__ = _version()
