"""vservo: eye-to-hand visual servoing of manipulators without joint sensors.

After E. Marchand, F. Chaumette, F. Spindler, M. Perrier, *Controlling an uninstrumented
manipulator by visual servoing*, IJRR 21(7), 2002.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("vservo")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"
