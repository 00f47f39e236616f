"""`pip install --no-build-isolation` of the source tree into a scratch
directory, then the module imported from there in a fresh interpreter
(ctest python.pip_install, and python.pip_install_fresh when
KRBMS_TEST_PIP_FRESH=ON; docs/python.md).

    python3 pip_install.py SOURCE_DIR SCRATCH_DIR [CMAKE_BUILD_DIR]

With CMAKE_BUILD_DIR, setup.py only builds the target krbms_python in that
already configured tree (seconds: the module is already built); without it,
setup.py configures a tree of its own with the Python module alone and builds
it (minutes: the whole library is compiled). Exit 0 when every check holds.
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys

src, scratch = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
reuse = sys.argv[3] if len(sys.argv) > 3 else None
shutil.rmtree(scratch, ignore_errors=True)
site = scratch / "site"
env = dict(os.environ, KRBMS_PIP_BUILD_DIR=str(scratch / "build"), PIP_NO_INPUT="1")
env.pop("PYTHONPATH", None)  # the module must come from the pip install, not build/python
env.pop("KRBMS_CMAKE_BUILD_DIR", None)
if reuse:
    env["KRBMS_CMAKE_BUILD_DIR"] = reuse
subprocess.run([sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--no-index",
                "--disable-pip-version-check", "--target", str(site), str(src)], env=env, check=True)

want_version = re.search(r"project\(krbms VERSION ([0-9.]+)", (src / "CMakeLists.txt").read_text()).group(1)
subprocess.run([sys.executable, str(pathlib.Path(__file__).with_name("install_check.py")), str(site), want_version],
               env=dict(env, PYTHONPATH=str(site)), cwd=scratch, check=True)
dist = sorted(p.name for p in site.glob("krbms-*.dist-info"))
assert dist == [f"krbms-{want_version}.dist-info"], dist
if not reuse:
    tree = scratch / "build" / "cmake"
    cache = (tree / "CMakeCache.txt").read_text()
    for opt in ["KRBMS_BUILD_TESTS", "KRBMS_BUILD_CLI", "KRBMS_BUILD_BENCH"]:
        assert f"{opt}:BOOL=OFF" in cache, opt
    assert not (tree / "krbms").exists() and not (tree / "tests" / "krbms_tests").exists(), "built more than the module"
print("pip install: ok")
