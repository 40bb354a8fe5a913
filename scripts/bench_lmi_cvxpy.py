"""Same margin SDP as crates/certify (docs/certification.md §4, §6), modelled in CVXPY
and solved by its Clarabel backend. Reads the system exported by the Rust bench
(BENCH_EXPORT), including the LMI form ("jensen": eq. (ΦJ), the default of lmi-tool;
"reciprocally_convex": eq. (Φ)). Prints one line per configuration: total time (model
build + canonicalisation + solve), Clarabel's own solve time, and t*.

Two models of the same certificate:
* "default"/"faer": the identical SDP Rust hands to Clarabel (symmetry-reduced: tied
  unknowns, one Φ_k per orbit of modes) — isolates modelling overhead;
* "direct": what a CVXPY user writes from the theorem — one symmetric variable per
  matrix, every mode's Φ_k. Same LMI form, same feasibility question and the same t*
  (the reduction is exact, docs §6.1); the ratio to Rust is the formulation's gain.
Each also with "-lean": Clarabel with lmi-tool's lean settings (no equilibration, no
iterative refinement, docs §11), so solver settings can be held equal.

Usage: python bench_lmi_cvxpy.py system.json [reps]
"""
import json
import sys
import time

import cvxpy as cp
import numpy as np


def build(sysd, direct=False):
    a = np.array(sysd["a"])
    modes = [(np.array(m["b"]), np.array(m["c"])) for m in sysd["modes"]]
    lam = np.array(sysd["rates"])
    h, r = sysd["h"], sysd["r"]
    rc = sysd.get("form", "jensen") == "reciprocally_convex"
    n = a.shape[0]
    nw = n // 2
    J = np.hstack([np.zeros((nw, nw)), np.eye(nw)])
    # Unknowns as in Rust: one scalar per solver column (entries tied by the symmetry of
    # the mode set share one, docs §6.1); each block is a fixed linear map of them.
    z = cp.Variable(sysd["n_cols"])
    t = cp.Variable()

    def block(name):
        b = next(b for b in sysd["blocks"] if b["name"] == name)
        m = b["n"]
        if direct:
            return cp.Variable((m, m), symmetric=True)
        cols = np.array(b["cols"])
        E = np.zeros((m * m, sysd["n_cols"]))
        for i in range(m):
            for j in range(m):
                E[i + j * m, cols[i, j]] = 1.0
        return cp.reshape(E @ z, (m, m), order="F")

    P = [block(f"P{k + 1}") for k in range(len(modes))]
    Q1 = block("Q1")
    S = block("S")
    R = block("R")
    kept = list(range(len(modes))) if direct else sysd["kept_modes"]
    # xi = [x(t); x(t - tau); (x(t - h)); vdot(t - tau)]
    sizes = [n, n, n, nw] if rc else [n, n, nw]
    dim = sum(sizes)
    offs = np.cumsum([0] + sizes[:-1])

    def sel(i):
        e = np.zeros((sizes[i], dim))
        e[:, offs[i]:offs[i] + sizes[i]] = np.eye(sizes[i])
        return e

    e = [sel(i) for i in range(len(sizes))]
    e1, e2, ew = e[0], e[1], e[-1]
    d1 = e1 - e2
    if rc:
        Q2 = block("Q2")
        X = block("X")
        e3 = e[2]
        d2 = e2 - e3
    cons = []
    for k, (b, c) in enumerate(modes):
        if k not in kept:
            continue  # implied by symmetry (docs §6.1)
        G = np.hstack([a, b] + ([np.zeros((n, n))] if rc else []) + [c @ J.T])
        lamP = sum(lam[k, j] * P[j] for j in range(len(modes)) if lam[k, j] != 0.0)
        He = e1.T @ P[k] @ G
        phi = (He + He.T + e1.T @ (lamP + Q1) @ e1 - (1 - r) * e2.T @ Q1 @ e2
               + G.T @ (J.T @ S @ J + h * h * R) @ G - (1 - r) * ew.T @ S @ ew - d1.T @ R @ d1)
        if rc:
            phi = phi + e1.T @ Q2 @ e1 - e3.T @ Q2 @ e3 - (d2.T @ R @ d2 + d1.T @ X @ d2 + d2.T @ X.T @ d1)
        phi = (phi + phi.T) / 2
        cons.append(-phi - t * np.eye(dim) >> 0)
    blocks = [(p, n) for p in P] + [(Q1, n)] + ([(Q2, n)] if rc else []) + [(S, nw)]
    for M, m in [(P[k], n) for k in kept] + blocks[len(P):]:
        cons.append((M + M.T) / 2 - t * np.eye(m) >> 0)
    if rc:
        RX = cp.bmat([[R, X], [X.T, R]])
        cons.append((RX + RX.T) / 2 - t * np.eye(2 * n) >> 0)
    else:
        cons.append((R + R.T) / 2 - t * np.eye(n) >> 0)
    cons.append(sum(cp.trace(M) for M, _ in blocks) + cp.trace(R) == 1)
    return cp.Problem(cp.Maximize(t), cons), t


def main():
    sysd = json.load(open(sys.argv[1]))
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    # Clarabel settings of lmi-tool's lean profile (docs §11), so the ratio can also be
    # read with the solver settings held equal.
    lean = {"direct_solve_method": "faer", "equilibrate_enable": False, "iterative_refinement_enable": False}
    configs = [("default", {}, False), ("faer", {"direct_solve_method": "faer"}, False),
               ("faer-lean", lean, False),
               ("direct", {"direct_solve_method": "faer"}, True), ("direct-lean", lean, True)]
    for label, opts, direct in configs:
        tot, sol, tval = [], [], None
        for _ in range(reps):
            t0 = time.perf_counter()
            prob, t = build(sysd, direct)
            try:
                prob.solve(solver=cp.CLARABEL, **opts)
            except Exception as e:  # e.g. a wheel without faer
                print(f"cvxpy {label} failed: {e}")
                break
            tot.append(time.perf_counter() - t0)
            sol.append(prob.solver_stats.solve_time or float("nan"))
            tval = t.value
        if tot:
            print(f"cvxpy {label} total_s {np.median(tot):.4f} clarabel_solve_s {np.median(sol):.4f} "
                  f"t* {tval:.6e} status {prob.status}")


if __name__ == "__main__":
    main()
