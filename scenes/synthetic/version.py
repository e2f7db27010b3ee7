"""The synthetic generator's version, in a module of its own: the bundled scenes' folder is named after it,
and finding that folder must not import the generator (SUMO, scipy, numba: about 2 s)."""

GENERATOR_VERSION = "2"  # 2: no vehicle pops into existence near the ego


def sumo_version() -> str:
    """The installed eclipse-sumo's version: the logs depend on it (its version is in every log's metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("eclipse-sumo")
    except PackageNotFoundError:
        return "unknown"
