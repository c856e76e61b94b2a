"""mecanav: navigation stack for a four-wheel mecanum robot.

The C core, plant and SIL are compiled into :mod:`mecanav._native` when the package is built;
the modules of this package wrap them with Python types and errors that name the argument.
"""

__version__ = "0.1.0"
