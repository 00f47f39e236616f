#!/usr/bin/env bash
# The Python route of docs/python.md, as `make python` runs it and as the ctest
# python.make_python_route runs it (the same script, the same arguments):
#
#   scripts/python-env.sh BUILD_DIR VENV_DIR
#
# 1. picks a Python that has what the module needs -- the interpreter the
#    CMake tree BUILD_DIR built the module for (its Python3_EXECUTABLE) first,
#    then Debian's /usr/bin/python3, then python3 on PATH -- and says what
#    each rejected one lacks. (A pyenv or venv python3 first on PATH often has
#    no wheel or NumPy, and no package index can be reached here: a plain
#    `pip install --no-build-isolation .` then stops at "invalid command
#    'bdist_wheel'".)
# 2. makes VENV_DIR a virtual environment of that Python with the system's
#    site packages (NumPy from python3-numpy), unless it already is one;
# 3. pip-installs krbms into it from this source tree, reusing BUILD_DIR's
#    already built module (setup.py's KRBMS_CMAKE_BUILD_DIR: seconds, no
#    recompile), with no package index;
# 4. imports krbms from the venv in a fresh interpreter and prints how to use it.
# Exits non-zero with the reason on the first step that fails.
set -euo pipefail

if [ $# -ne 2 ]; then
  echo "usage: scripts/python-env.sh BUILD_DIR VENV_DIR" >&2
  exit 2
fi
src=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "$1" 2>/dev/null && pwd) || { echo "python-env: build folder $1 does not exist (run make build first)" >&2; exit 1; }
venv_arg=$2
case $venv_arg in
  /*) venv=$venv_arg ;;
  *) venv=$PWD/$venv_arg ;;  # the make default is .venv, relative to where make runs
esac
cache="$build/CMakeCache.txt"
[ -f "$cache" ] || { echo "python-env: $build is not a configured CMake tree (no CMakeCache.txt; run make build)" >&2; exit 1; }
if ! grep -q '^KRBMS_PYTHON:BOOL=ON' "$cache"; then
  echo "python-env: $build was configured with -DKRBMS_PYTHON=OFF: the module is not built there" >&2
  exit 1
fi

# What the module and the pip route need from an interpreter.
need='import sys, venv, ensurepip, numpy, setuptools, wheel, pip; assert sys.version_info >= (3, 9)'
built_for=$(sed -n 's/^_\{0,1\}Python3_EXECUTABLE:[A-Z]*=//p' "$cache" | head -n 1)
py=""
for cand in "$built_for" /usr/bin/python3 "$(command -v python3 || true)"; do
  [ -n "$cand" ] && [ -x "$cand" ] || continue
  if why=$("$cand" -c "$need" 2>&1); then
    py=$cand
    break
  fi
  echo "python-env: skipping $cand: $(printf '%s\n' "$why" | tail -n 1)" >&2
done
if [ -z "$py" ]; then
  echo "python-env: no Python here has venv, NumPy, setuptools, wheel and pip;" \
       "install python3-venv python3-numpy python3-setuptools python3-wheel python3-pip (make deps)" >&2
  exit 1
fi
# The extension is built for one interpreter ABI: the chosen Python must match it.
suffix=$("$py" -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')
if [ ! -f "$build/python/krbms$suffix" ]; then
  echo "python-env: $build/python has no krbms$suffix for $py (built for ${built_for:-an unknown Python});" \
       "run make build, or reconfigure with -DPython3_EXECUTABLE=$py" >&2
  exit 1
fi

if [ -x "$venv/bin/python" ] && [ -f "$venv/pyvenv.cfg" ]; then
  echo "python-env: reusing the virtual environment $venv"
else
  "$py" -m venv --system-site-packages "$venv"
fi
KRBMS_CMAKE_BUILD_DIR="$build" KRBMS_PIP_BUILD_DIR="$build/pip" PIP_NO_INPUT=1 \
  "$venv/bin/python" -m pip install --quiet --no-build-isolation --no-deps --no-index \
  --disable-pip-version-check --force-reinstall "$src"
# From a neutral folder, so the source tree's files cannot stand in for the install.
(cd / && env -u PYTHONPATH "$venv/bin/python" -c \
  'import krbms, numpy; print("python-env: krbms", krbms.__version__, "from", krbms.__file__)')
echo "python-env: ready. Use it as"
echo "  $venv_arg/bin/python -c 'import krbms; print(krbms.simulate(\"RW9\", \"S5\", \"kr\"))'"
echo "  or: source $venv_arg/bin/activate"
