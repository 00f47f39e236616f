#!/usr/bin/env python3
"""The layer check fails on an upward include and passes a downward one.

Builds tiny trees in a temporary folder and runs check_layers.py on them.
Usage: check_layers_test.py PATH/TO/check_layers.py
"""
import os
import subprocess
import sys
import tempfile


def run(check, files):
    with tempfile.TemporaryDirectory() as root:
        for rel, text in files.items():
            path = os.path.join(root, rel)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "w") as f:
                f.write(text)
        r = subprocess.run([sys.executable, check, root], capture_output=True, text=True)
        return r.returncode, r.stdout


def main():
    check = sys.argv[1]
    cases = [
        # (files, expected exit code, text the output must contain)
        ({"include/krbms/sim/a.hpp": '#include "krbms/control/b.hpp"\n#include "krbms/base/c.hpp"\n'}, 0, "0 violation"),
        ({"include/krbms/control/a.hpp": '#include "krbms/sim/b.hpp"\n'}, 1, "include/krbms/control/a.hpp:1"),
        ({"src/study/a.cpp": '\n#include "krbms/io/x.hpp"\n'}, 1, "src/study/a.cpp:2: includes krbms/io/"),
        ({"src/report/a.cpp": '#include <krbms/jobs/x.hpp>\n'}, 1, "jobs is above report"),
        ({"include/krbms/base/a.hpp": '#include "krbms/experiments/x.hpp"\n'}, 1, "not a layer"),
        ({"src/misc/a.cpp": "int x;\n"}, 1, "not in a layer folder"),
        ({"apps/cli/main.cpp": '#include "krbms/jobs/reproduce.hpp"\n'}, 0, "0 violation"),
    ]
    failed = 0
    for files, code, text in cases:
        rc, out = run(check, files)
        if rc != code or text not in out:
            failed += 1
            print(f"FAIL {list(files)}: exit {rc} (want {code}), output:\n{out}")
    print(f"{len(cases) - failed}/{len(cases)} cases")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
