"""The compiled kernels (vservo_cli/kernels/_native.c): optional, so that a machine without a C compiler
installs vservo all the same and runs on the pure-Python kernels."""

import sys

from setuptools import Extension, setup

# Contracting a·b + c into one fused multiply-add would round differently from the Python kernels.
flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
setup(
    ext_modules=[
        Extension("vservo_cli.kernels._native", ["vservo_cli/kernels/_native.c"], extra_compile_args=flags, optional=True)
    ]
)
