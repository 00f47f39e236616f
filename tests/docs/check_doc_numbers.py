#!/usr/bin/env python3
"""Fails when a deterministic number in the docs no longer matches the program
(issue 30 item 9). Two checks, each naming the line that differs:
 1. Every table line of the README's result sections (from "## The main job"
    to "## Safety supervisor": the claims table, the claims on the literature
    cells, Table 3 beside the twin, the headline and the recommended-controller
    tables) appears verbatim in the report.md of `krbms reproduce` -- what
    `make run` writes (base seed 0, 20 trials).
 2. Every row of docs/near-oracle.md's robustness table ("| mismatch | K-only
    | ...", mean / p95 OV [mV] / t80 over the oracle's per method) equals the
    row rebuilt from `krbms robustness`'s robustness.json (20 trials, base
    seed 0; full precision, so the rounding is the page's).
Timings, sizes and the map are not checked: they are measurements or prose.
Usage: check_doc_numbers.py KRBMS_CLI SOURCE_DIR
"""
import json
import os
import subprocess
import sys
import tempfile


def section(lines, start, end):
    out, inside = [], False
    for l in lines:
        if l.startswith(start):
            inside = True
        elif inside and l.startswith(end):
            break
        elif inside:
            out.append(l)
    return out


def run(cli, args):
    r = subprocess.run([cli] + args, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"krbms {' '.join(args)} exited {r.returncode}: {r.stderr.strip()[:400]}")


LABELS = {"K-only": "konly", "K-R": "kr", "KR_linear": "kr_linear", "MPC": "mpc", "K-OF": "kof", "EKF": "ekf",
          "K-DO": "kdo", "K-AD": "kad", "Oracle": "oracle"}


def main():
    cli, src = sys.argv[1], sys.argv[2]
    bad = []
    readme = open(os.path.join(src, "README.md"), encoding="utf-8").read().split("\n")
    near = open(os.path.join(src, "docs", "near-oracle.md"), encoding="utf-8").read().split("\n")
    with tempfile.TemporaryDirectory() as tmp:
        run(cli, ["reproduce", "--out", os.path.join(tmp, "rep"), "--quiet"])
        report = open(os.path.join(tmp, "rep", "report.md"), encoding="utf-8").read()
        lines = [l for l in section(readme, "## The main job", "## Safety supervisor") if l.startswith("| ")]
        for l in lines:
            if l not in report:
                bad.append(f"README.md: not in krbms reproduce's report.md: {l[:160]}")
        run(cli, ["robustness", "--out", os.path.join(tmp, "rob"), "--quiet"])
        classes = json.load(open(os.path.join(tmp, "rob", "robustness.json"), encoding="utf-8"))["results"]["classes"]
    got = {(c["mismatch"], c["method"]): c for c in classes}
    header = next((l for l in near if l.startswith("| mismatch | K-only")), None)
    if header is None:
        bad.append("docs/near-oracle.md: no robustness table (| mismatch | K-only | ...)")
        methods = []
    else:
        methods = [c.strip().strip("*").replace(" (tuned)", "") for c in header.strip("|").split("|")[1:]]
    checked = 0
    for l in near:
        if not l.startswith("| ") or l == header or l.startswith("|---"):
            continue
        cells = [c.strip() for c in l.strip("|").split("|")]
        if len(cells) != len(methods) + 1 or "/" not in cells[1]:
            continue  # another table of the page
        for m, cell in zip(methods, cells[1:]):
            row = got.get((cells[0], LABELS.get(m, m)))
            if row is None:
                bad.append(f"docs/near-oracle.md: {cells[0]} {m}: no such class and method in krbms robustness's output")
                continue
            want = f"{row['mean_ov_mV']:.1f} / {row['p95_ov_mV']:.1f} / {row['mean_t80_over_oracle']:.3f}"
            checked += 1
            if cell.strip("*") != want:
                bad.append(f"docs/near-oracle.md: {cells[0]} {m}: the page says {cell}, krbms robustness gives {want}")
    for b in bad:
        print(b)
    print(f"check_doc_numbers: {len(lines)} README table lines, {checked} near-oracle cells, {len(bad)} mismatch(es)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
