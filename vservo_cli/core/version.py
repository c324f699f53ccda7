"""The installed version of vservo, read on demand: importlib.metadata costs every command ~40 ms."""

import functools
from importlib.metadata import PackageNotFoundError, version


@functools.cache
def installed_version() -> str:
    """The version pip installed, or 0.0.0+unknown in a source tree that was not installed."""
    try:
        return version("vservo")
    except PackageNotFoundError:
        return "0.0.0+unknown"
