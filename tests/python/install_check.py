"""Run by the interpreter an install route produced, in a fresh process:

    PYTHON install_check.py EXPECTED_DIR VERSION

Checks that `import krbms` finds the module under EXPECTED_DIR (not a build
tree), at VERSION, and that one charge conserves charge: the SOC gained equals
the delivered Ah over the true capacity Q_fresh * SOH (Coulomb counting, an
identity independent of the controller). Used by pip_install.py and
make_python_route.py.
"""
import math
import os
import sys

expected_dir, want_version = os.path.realpath(sys.argv[1]), sys.argv[2]
import numpy  # noqa: F401  -- the module's traces need it from this interpreter
import krbms

where = os.path.realpath(krbms.__file__)
assert where.startswith(expected_dir + os.sep), (where, expected_dir)
assert krbms.__version__ == want_version, krbms.__version__
cell, sc = krbms.Cell("RW9"), krbms.Scenario("S5")
r = krbms.simulate(cell, sc, "kdo", seed=1, trace=False).metrics
gained = r["throughput_ah"] / (cell.q_fresh_ah * sc.soh)
assert math.isclose(r["final_soc"], sc.soc0 + gained, rel_tol=1e-9), (r["final_soc"], sc.soc0 + gained)
assert r["reached_80"] and 0 < r["t80_s"] < sc.horizon_s, r
print("imported", where, "version", krbms.__version__, "t80", r["t80_s"], "s")
