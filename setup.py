"""Build of forcesense's optional compiled core, ``forcesense._core._fast`` (C++ over Pinocchio).

Everything else is in pyproject.toml. The extension compiles against the Pinocchio, Boost and
Eigen headers of the ``pin`` and ``cmeel-eigen`` wheels (the ``cmeel.prefix`` folder of the
environment that builds it) and is optional: without a compiler or those headers the install
goes on and forcesense uses its NumPy implementation of the same maths (``forcesense._core``
says which one runs). Build it in the environment that runs it (``make`` does:
``pip install --no-build-isolation``), since it must match that environment's Pinocchio.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


def _cmeel_prefixes() -> list[Path]:
    """Every ``cmeel.prefix`` folder on sys.path, the one holding Pinocchio first."""
    found: list[Path] = []
    spec = importlib.util.find_spec("pinocchio")
    if spec is not None and spec.origin is not None:
        for parent in Path(spec.origin).resolve().parents:
            if parent.name == "cmeel.prefix":
                found.append(parent)
                break
    for entry in sys.path:
        candidate = Path(entry or ".") / "cmeel.prefix"
        if candidate.is_dir() and candidate.resolve() not in found:
            found.append(candidate.resolve())
    return found


class _BuildCore(build_ext):
    """build_ext that finds the cmeel headers and libraries when it runs (not at import)."""

    def build_extensions(self) -> None:
        import pybind11

        prefixes = _cmeel_prefixes()
        includes = [pybind11.get_include()]
        for prefix in prefixes:
            includes.append(str(prefix / "include"))
            if (prefix / "include" / "eigen3").is_dir():
                includes.append(str(prefix / "include" / "eigen3"))
        libs = [str(p / "lib") for p in prefixes if (p / "lib").is_dir()]
        for ext in self.extensions:
            ext.include_dirs.extend(includes)
            ext.library_dirs.extend(libs)
            # the installed layout (site-packages/forcesense/_core → site-packages/cmeel.prefix)
            # and the build environment's own folder
            ext.runtime_library_dirs.extend(["$ORIGIN/../../cmeel.prefix/lib", *libs])
        super().build_extensions()


_core = Extension(
    "forcesense._core._fast",
    sources=["src/forcesense/_core/fast.cpp"],
    depends=[
        f"src/forcesense/_core/{h}.hpp"
        for h in ("common", "detector", "monitor", "observer", "wrench")
    ],
    language="c++",
    define_macros=[
        ("NDEBUG", None),
        ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
        ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
        ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
        ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
        ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
    ],
    extra_compile_args=[
        "-std=c++17",
        "-O3",
        "-fopenmp",
        "-fvisibility=hidden",
        "-g0",
        "-Wno-deprecated-declarations",
        "-Wno-maybe-uninitialized",  # (Eigen's fixed-capacity matrices: a known false alarm)
    ],
    extra_link_args=["-fopenmp"],
    libraries=["pinocchio_default", "boost_serialization"],
    optional=True,
)

setup(ext_modules=[_core], cmdclass={"build_ext": _BuildCore})
