"""ctest python.make_python_route: the Python route docs/python.md gives a new
user, run exactly as `make python` runs it, then its failure modes.

    /usr/bin/python3 make_python_route.py SOURCE_DIR BUILD_DIR SCRATCH_DIR

1. The Makefile's `python` target runs `bash scripts/python-env.sh $(BUILD) $(VENV)`
   (read from the Makefile, so the two cannot drift apart); this runs that
   command with BUILD_DIR and SCRATCH_DIR/venv.
2. The venv's own interpreter, started in a fresh process with no PYTHONPATH,
   imports krbms from the venv's site-packages, with NumPy, and charges a cell
   (install_check.py). A second run reuses the venv and still succeeds.
3. Refusals with a reason: a build folder without the module, and setup.py
   under an interpreter that lacks `wheel` (what a pyenv python3 first on PATH
   gives: pip's bare "invalid command 'bdist_wheel'" before this check).
"""
import os
import pathlib
import re
import shutil
import subprocess
import sys

src, build, scratch = (pathlib.Path(a).resolve() for a in sys.argv[1:4])
shutil.rmtree(scratch, ignore_errors=True)
scratch.mkdir(parents=True)
env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "KRBMS_CMAKE_BUILD_DIR", "VIRTUAL_ENV")}

makefile = (src / "Makefile").read_text()
rule = re.search(r"^python: build\n\t(.+)$", makefile, re.M)
assert rule, "Makefile: no `python: build` rule"
assert rule.group(1).strip() == "bash scripts/python-env.sh $(BUILD) $(VENV)", rule.group(1)


def route(build_dir, venv, cwd=None):
    cmd = ["bash", str(src / "scripts" / "python-env.sh"), str(build_dir), str(venv)]
    return subprocess.run(cmd, env=env, cwd=cwd or src, capture_output=True, text=True)


# As `make python` runs it: the venv given relative to the folder make runs in (VENV ?= .venv).
venv = scratch / ".venv"
for attempt in ("fresh", "reused"):
    r = route(build, ".venv", cwd=scratch)
    assert r.returncode == 0, (attempt, r.stdout, r.stderr)
    assert ".venv/bin/python -c" in r.stdout, r.stdout  # the line it prints is the path as given
    assert "python-env: ready" in r.stdout, r.stdout
    assert ("reusing the virtual environment" in r.stdout) == (attempt == "reused"), r.stdout
    vpy = venv / "bin" / "python"
    assert (venv / "pyvenv.cfg").read_text().count("include-system-site-packages = true") == 1
    want_version = re.search(r"project\(krbms VERSION ([0-9.]+)", (src / "CMakeLists.txt").read_text()).group(1)
    site = subprocess.run([str(vpy), "-c", "import sysconfig; print(sysconfig.get_paths()['platlib'])"],
                          env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert pathlib.Path(site).resolve().is_relative_to(venv.resolve()), site
    subprocess.run([str(vpy), str(src / "tests" / "python" / "install_check.py"), site, want_version],
                   env=env, cwd=scratch, check=True)

# A build folder configured without the module: refused, naming the option.
fake = scratch / "no-python-build"
fake.mkdir()
(fake / "CMakeCache.txt").write_text("KRBMS_PYTHON:BOOL=OFF\n")
r = route(fake, scratch / "venv-refused")
assert r.returncode != 0 and "-DKRBMS_PYTHON=OFF" in r.stderr, (r.returncode, r.stderr)
assert not (scratch / "venv-refused").exists(), "a venv was made for a build without the module"
r = route(scratch / "missing", scratch / "venv-refused")
assert r.returncode != 0 and "does not exist" in r.stderr, (r.returncode, r.stderr)

# setup.py under an interpreter without wheel: our reason, with the route that works.
block = ("import sys, runpy; sys.modules['wheel'] = None; sys.argv = ['setup.py', '--version']; "
         f"runpy.run_path({str(src / 'setup.py')!r}, run_name='__main__')")
r = subprocess.run([sys.executable, "-c", block], env=dict(env, KRBMS_PIP_BUILD_DIR=str(scratch / "pip")),
                   cwd=scratch, capture_output=True, text=True)
assert r.returncode != 0, r.stdout
assert "has no wheel" in r.stderr and "make python" in r.stderr, r.stderr
print("make python route: ok")
