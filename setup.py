"""The compiled kernels (vservo_cli/kernels/native/: one C file a section of kernels/python.py, over
one argument helper): optional, so that a machine without a C compiler installs vservo all the same
and runs on the pure-Python kernels. Built against Python's limited API of 3.11, so that one abi3
wheel serves every CPython from 3.11 on."""

import sys
from glob import glob

from setuptools import Extension, setup

NATIVE = "vservo_cli/kernels/native"
# Contracting a·b + c into one fused multiply-add would round differently from the Python kernels.
flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
setup(
    ext_modules=[
        Extension(
            "vservo_cli.kernels._native",
            [f"{NATIVE}/module.c"],  # one translation unit: it includes the other files (kernels.h says why)
            depends=sorted(set(glob(f"{NATIVE}/*.[ch]")) - {f"{NATIVE}/module.c"}),
            extra_compile_args=flags,
            define_macros=[("Py_LIMITED_API", "0x030B0000")],
            py_limited_api=True,
            optional=True,
        )
    ],
    options={"bdist_wheel": {"py_limited_api": "cp311"}},
)
