#!/usr/bin/env python3
"""Fails when the light headers get heavy again (issue 26 item 4).

Three rules, each naming the include chain that breaks it:
 1. No header of the host layers (include/krbms/{sim,study,io,report,jobs})
    reaches a controller's class (control/kr.hpp, ekf.hpp, supervisor.hpp,
    ... the headers that define a stepping class) or Eigen. The
    configurations (control/*_config.h, supervisor_config.hpp) and the
    interface (controller.hpp) are fine: they are what a header carries
    without stepping anything.
 2. sim/simulate.hpp -- what every job and front end includes to run a
    charge -- reaches none of <cmath>, <functional>, <memory>, <algorithm>,
    <random>, <iostream>, <sstream>, <map>, nlohmann-json, toml++ or CLI11
    (base/fmath.hpp stands for <cmath>).
 3. src/jobs/charge_jobs.cpp, preprocessed by the compiler, is under 40 000
    lines (it was 128 000, then 65 000; 33 431 with g++ 12 on 2026-12-23).
Every rule reads the compiler's own include tree (g++/clang++ -H), so
conditional includes count as the compiler takes them.
Usage: check_header_weight.py [--only H1,H2] SOURCE_DIR CXX [include dirs...]
  --only: check these host headers (krbms/<layer>/<file>) alone for rule 1
  (the self-test's planted copy; rules 2 and 3 always run).
"""
import concurrent.futures
import os
import re
import subprocess
import sys

STEPPING = {f"krbms/control/{n}.hpp" for n in
            ("cccv", "mpc", "konly", "kr", "ridge", "kof", "kdo", "ekf", "observer", "supervisor", "controllers")}
HEAVY_STD = {"cmath", "functional", "memory", "algorithm", "random", "iostream", "sstream", "map"}
HEAVY_LIB = ("Eigen/", "nlohmann/", "toml++/", "CLI/")
LINE_LIMIT = 40000


def tree(cxx, dirs, path):
    """(lines of the preprocessed file, [(include, chain)], error) from the compiler's -H tree."""
    cmd = [cxx, "-std=c++17", "-E", "-H", "-x", "c++", path] + [f"-I{d}" for d in dirs]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        errors = [l for l in out.stderr.splitlines() if "error" in l]
        return 0, [], f"{path}: the preprocessor failed: {' | '.join(errors)[:400]}"
    stack, found = [], []
    for line in out.stderr.splitlines():
        m = re.match(r"^(\.+) (.*)$", line)
        if not m:
            continue
        depth, name = len(m.group(1)), m.group(2)
        for d in dirs:  # a krbms header by its include name, a system one by its path
            if name.startswith(d.rstrip("/") + "/"):
                name = name[len(d.rstrip("/")) + 1:]
        name = re.sub(r"^.*/c\+\+/[0-9]+/", "", name)
        name = re.sub(r"^.*/(eigen3|include)/(Eigen|nlohmann|toml\+\+|CLI)/", r"\2/", name)
        del stack[depth - 1:]
        stack.append(name)
        found.append((name, list(stack)))
    return out.stdout.count("\n"), found, None


def main():
    args = sys.argv[1:]
    only = None
    if args and args[0] == "--only":
        only, args = set(args[1].split(",")), args[2:]
    root, cxx, dirs = os.path.abspath(args[0]), args[1], args[2:]
    bad = []
    inc = os.path.join(root, "include")
    host = [os.path.join(inc, "krbms", layer, f) for layer in ("sim", "study", "io", "report", "jobs")
            for f in sorted(os.listdir(os.path.join(inc, "krbms", layer)))
            if only is None or f"krbms/{layer}/{f}" in only]
    jobs = host + [os.path.join(inc, "krbms", "sim", "simulate.hpp"), os.path.join(root, "src", "jobs", "charge_jobs.cpp")]
    with concurrent.futures.ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        trees = list(pool.map(lambda p: tree(cxx, dirs, p), jobs))
    bad += [t[2] for t in trees if t[2]]
    for path, (_, found, _) in zip(host, trees):
        rel = os.path.relpath(path, root)
        for name in sorted({n for n, _ in found if n in STEPPING or n.startswith("Eigen/")}):
            chain = next(c for n, c in found if n == name)
            bad.append(f"{rel}: reaches {name} ({' -> '.join(chain)}): a controller's class (or Eigen) "
                       "outside the control layer; include its *_config.h instead")
    for name in sorted({n for n, _ in trees[-2][1] if n in HEAVY_STD or n.startswith(HEAVY_LIB)}):
        chain = next(c for n, c in trees[-2][1] if n == name)
        bad.append(f"include/krbms/sim/simulate.hpp: reaches <{name}> ({' -> '.join(chain)})")
    lines = trees[-1][0]
    if lines >= LINE_LIMIT:
        bad.append(f"src/jobs/charge_jobs.cpp: preprocesses to {lines} lines, not under {LINE_LIMIT}")
    for b in bad:
        print(b)
    print(f"check_header_weight: {len(host)} host headers, charge_jobs.cpp {lines} lines, {len(bad)} violation(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
