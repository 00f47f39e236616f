#!/usr/bin/env bash
# Installs the Debian packages krbms needs, only those that are missing.
set -euo pipefail
pkgs=(build-essential cmake ninja-build libeigen3-dev libboost-dev libcli11-dev libtomlplusplus-dev nlohmann-json3-dev
      libfmt-dev libgtest-dev libbenchmark-dev gnuplot-nox libmatio-dev libnlopt-cxx-dev pkg-config
      python3-dev pybind11-dev python3-numpy python3-pytest python3-pandas  # Python module, to_pandas() (docs/python.md); .plot(): python3-matplotlib
      python3-setuptools python3-pip python3-wheel python3-venv  # make python, pip install --no-build-isolation . (pyproject.toml)
      libopenmpi-dev openmpi-bin                             # krbms grid --mpi (docs/cluster.md)
      clang libclang-rt-14-dev)                              # krbms_fuzz: libFuzzer (ctest fuzz.*, make fuzz; docs/safety.md)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO=sudo
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
