#!/usr/bin/env python3
"""Fails when a source file includes a header of a higher layer.

The layers, lowest first (README "Map of the code"):
  base < control < sim < study < io < report < jobs < front ends
(front ends: apps/cli, bindings/c, bindings/python, bench, tests, examples).
A file's layer is the folder it lives in: include/krbms/<layer>/ or
src/<layer>/. It may include its own layer and any layer below it; the
firmware core (base, control) may include nothing of the host layers.
Usage: check_layers.py SOURCE_DIR   (exit 0: clean; 1: violations, listed)
"""
import os
import re
import sys

LAYERS = ["base", "control", "sim", "study", "io", "report", "jobs"]
RANK = {name: k for k, name in enumerate(LAYERS)}
FRONT = len(LAYERS)  # apps, bindings, bench, tests, examples
INCLUDE = re.compile(r'^[ \t]*#[ \t]*include\s*[<"]krbms/([a-z_]+)/', re.M)


def layer_of(rel):
    parts = rel.split("/")
    if parts[0] == "include" and len(parts) > 2 and parts[1] == "krbms":
        return RANK.get(parts[2])
    if parts[0] == "src" and len(parts) > 1:
        return RANK.get(parts[1])
    if parts[0] in ("apps", "bindings", "bench", "tests", "examples"):
        return FRONT
    return None


def main():
    root = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else ".")
    bad, checked = [], 0
    for top in ("include", "src", "apps", "bindings", "bench", "tests", "examples"):
        for d, _, files in os.walk(os.path.join(root, top)):
            for f in files:
                if not f.endswith((".hpp", ".cpp", ".h", ".c")):
                    continue
                rel = os.path.relpath(os.path.join(d, f), root)
                own = layer_of(rel)
                if own is None:
                    bad.append(f"{rel}: not in a layer folder ({', '.join(LAYERS)})")
                    continue
                checked += 1
                text = open(os.path.join(d, f), encoding="utf-8", errors="replace").read()
                for m in INCLUDE.finditer(text):
                    target = m.group(1)
                    if target not in RANK:
                        line = text.count("\n", 0, m.start()) + 1
                        bad.append(f"{rel}:{line}: includes krbms/{target}/, which is not a layer")
                    elif RANK[target] > own:
                        line = text.count("\n", 0, m.start()) + 1
                        bad.append(f"{rel}:{line}: includes krbms/{target}/ ({target} is above "
                                   f"{LAYERS[own] if own < FRONT else 'front end'})")
    for b in bad:
        print(b)
    print(f"check_layers: {checked} files, {len(bad)} violation(s)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
