"""Builds the Python module krbms with CMake for `pip install --no-build-isolation .`

Configures the project with the Python module alone (no CLI, tests, benchmarks,
examples or install rules: -DKRBMS_BUILD_CLI=OFF ... -DKRBMS_PYTHON_REQUIRED=ON),
builds the target krbms_python and puts the extension where setuptools
packs it. Uses cmake from PATH and, when it is there, ninja. See docs/python.md.

Environment:
  KRBMS_PIP_BUILD_DIR    scratch directory (default: build-pip/ in the source tree):
                         <it>/cmake is the CMake build tree, <it>/setuptools setuptools' own.
  KRBMS_CMAKE_BUILD_DIR  instead, an already configured krbms build tree with the
                         Python module on (e.g. build): only `cmake --build <it> --target
                         krbms_python` runs there, nothing is reconfigured.
  CMAKE_ARGS             more arguments for the configure step (e.g. a compiler launcher).
  KRBMS_BUILD_JOBS       parallel jobs (default: the CPU count).
"""
import os
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

ROOT = Path(__file__).resolve().parent


def require_build_tools():
    """Stop with the route that works when this interpreter cannot build or run the module.

    A Python without `wheel` makes pip fail with "invalid command 'bdist_wheel'"
    (no package index can fetch it here, hence --no-build-isolation); one without
    NumPy builds a module that fails at its first trace. `make python` picks a
    Python that has both (scripts/python-env.sh, docs/python.md).
    """
    missing = []
    for name in ("wheel", "numpy"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        sys.exit(f"setup.py: {sys.executable} has no {' or '.join(missing)}, so pip cannot build krbms for it "
                 f"(the error would be \"invalid command 'bdist_wheel'\" or a failed import). On Debian run "
                 f"`make python` (a venv of /usr/bin/python3 with the system's NumPy, wheel and setuptools), or "
                 f"`/usr/bin/python3 -m pip install --no-build-isolation .`; see docs/python.md.")


require_build_tools()
SCRATCH = Path(os.environ.get("KRBMS_PIP_BUILD_DIR") or ROOT / "build-pip").resolve()
SCRATCH.mkdir(parents=True, exist_ok=True)


def version():
    text = (ROOT / "CMakeLists.txt").read_text()
    m = re.search(r"project\(krbms VERSION ([0-9]+\.[0-9]+\.[0-9]+)", text)
    if not m:
        raise RuntimeError("CMakeLists.txt: no project(krbms VERSION x.y.z)")
    return m.group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        dest = Path(self.get_ext_fullpath(ext.name)).resolve()
        jobs = os.environ.get("KRBMS_BUILD_JOBS") or str(os.cpu_count() or 1)
        reuse = os.environ.get("KRBMS_CMAKE_BUILD_DIR")
        if reuse:
            tree = Path(reuse).resolve()
            if not (tree / "CMakeCache.txt").is_file():
                raise RuntimeError(f"KRBMS_CMAKE_BUILD_DIR={reuse}: not a configured CMake build tree")
        else:
            tree = SCRATCH / "cmake"
            args = ["cmake", "-S", str(ROOT), "-B", str(tree), "-DCMAKE_BUILD_TYPE=Release",
                    f"-DPython3_EXECUTABLE={sys.executable}", "-DKRBMS_PYTHON=ON", "-DKRBMS_PYTHON_REQUIRED=ON",
                    "-DKRBMS_BUILD_CLI=OFF", "-DKRBMS_BUILD_TESTS=OFF", "-DKRBMS_BUILD_BENCH=OFF",
                    "-DKRBMS_BUILD_EXAMPLES=OFF", "-DKRBMS_INSTALL=OFF"]
            if shutil.which("ninja") and not (tree / "CMakeCache.txt").exists():
                args += ["-G", "Ninja"]
            args += shlex.split(os.environ.get("CMAKE_ARGS", ""))
            subprocess.check_call(args)
        subprocess.check_call(["cmake", "--build", str(tree), "--target", "krbms_python", "-j", jobs])
        built = tree / "python" / ("krbms" + sysconfig.get_config_var("EXT_SUFFIX"))
        if not built.is_file():
            found = sorted(p.name for p in (tree / "python").glob("krbms*"))
            raise RuntimeError(f"{built} was not built (found {found}): was the tree configured for {sys.executable}?")
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(built, dest)


setup(
    version=version(),
    ext_modules=[Extension("krbms", sources=[])],
    cmdclass={"build_ext": CMakeBuild},
    zip_safe=False,
    # Keep setuptools' files out of the source tree's build/ (the CMake build of `make`).
    options={"build": {"build_base": str(SCRATCH / "setuptools")},
             "egg_info": {"egg_base": str(SCRATCH)}},
)
