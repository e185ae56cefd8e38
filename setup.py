"""Builds the C runtime (csrc/) into a shared library the package loads with ctypes.

The library has no Python API of its own; ``ehatrack.runtime.binding`` binds its C
functions.  Sources are the same files CMake builds for embedded targets.
"""
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = Path(__file__).parent
SOURCES = sorted(str(p.relative_to(HERE)) for p in (HERE / "csrc" / "src").rglob("*.c"))
# The real-time part (csrc/src/rt: executor, I/O drivers, HIL server) needs POSIX
# threads; its Comedi driver is built when comedilib is installed.
LIBRARIES = ["m", "pthread"]
MACROS = []
if any(Path(d, "comedilib.h").exists() for d in ("/usr/include", "/usr/local/include")):
    LIBRARIES.append("comedi")
    MACROS.append(("EHA_HAVE_COMEDI", "1"))


class BuildRuntime(build_ext):
    """Build the runtime as a plain shared library (no PyInit symbol needed)."""

    def get_export_symbols(self, ext):
        return []


setup(
    ext_modules=[
        Extension(
            "ehatrack.runtime._eharuntime",
            sources=SOURCES,
            include_dirs=["csrc/include", "csrc/src"],
            extra_compile_args=["-std=c99", "-O2", "-flto", "-fno-semantic-interposition", "-Wall", "-Wextra", "-Werror"],
            # LTO and no semantic interposition let the compiler inline the blocks
            # into the runner across files: about 25 % off the closed-loop step.
            extra_link_args=["-O2", "-flto"],
            libraries=LIBRARIES,
            define_macros=MACROS,
        )
    ],
    cmdclass={"build_ext": BuildRuntime},
)
