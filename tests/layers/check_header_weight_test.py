#!/usr/bin/env python3
"""The header-weight check catches what it is for: on a copy of the headers
with <functional> planted in sim/sensors.hpp and control/kdo.hpp planted in
io/grid_json.hpp, it fails naming both chains and the line count; on the
untouched copy it passes.
Usage: check_header_weight_test.py CHECK SOURCE_DIR CXX EIGEN_DIR
"""
import os
import shutil
import subprocess
import sys
import tempfile


def run(check, root, cxx, eigen):
    inc = os.path.join(root, "include")
    # Rule 1 on the planted header and one that includes it (not all 75: the full check is its own test).
    only = "krbms/io/grid_json.hpp,krbms/report/grid_report.hpp"
    return subprocess.run([sys.executable, check, "--only", only, root, cxx, inc,
                           os.path.join(root, "bindings", "c", "include"), eigen], capture_output=True, text=True)


def main():
    check, src, cxx, eigen = sys.argv[1:5]
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(os.path.join(src, "include"), os.path.join(tmp, "include"))
        shutil.copytree(os.path.join(src, "bindings", "c", "include"), os.path.join(tmp, "bindings", "c", "include"))
        os.makedirs(os.path.join(tmp, "src", "jobs"))
        shutil.copy(os.path.join(src, "src", "jobs", "charge_jobs.cpp"), os.path.join(tmp, "src", "jobs"))
        clean = run(check, tmp, cxx, eigen)
        if clean.returncode != 0:
            print("the untouched copy fails:\n" + clean.stdout + clean.stderr)
            return 1
        sensors = os.path.join(tmp, "include", "krbms", "sim", "sensors.hpp")
        text = open(sensors).read()
        open(sensors, "w").write(text.replace("#pragma once\n", "#pragma once\n#include <functional>\n", 1))
        grid = os.path.join(tmp, "include", "krbms", "io", "grid_json.hpp")
        text = open(grid).read()
        open(grid, "w").write(text.replace("#pragma once\n", "#pragma once\n#include \"krbms/control/kdo.hpp\"\n", 1))
        out = run(check, tmp, cxx, eigen)
        want = ["include/krbms/io/grid_json.hpp: reaches krbms/control/kdo.hpp",
                "include/krbms/report/grid_report.hpp: reaches krbms/control/kdo.hpp",
                "include/krbms/sim/simulate.hpp: reaches <functional> (",
                "krbms/sim/sensors.hpp -> functional)",
                "src/jobs/charge_jobs.cpp: preprocesses to"]
        missing = [w for w in want if w not in out.stdout]
        if out.returncode != 1 or missing:
            print(f"rc {out.returncode}, missing {missing}:\n{out.stdout}{out.stderr}")
            return 1
    print("check_header_weight catches a heavy include and a controller class")
    return 0


if __name__ == "__main__":
    sys.exit(main())
