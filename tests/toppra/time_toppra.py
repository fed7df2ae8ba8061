"""Time the public `toppra` package (Python, seidel solver) on the anchor instances, to set its
figures beside `toptrack bench`'s in the same run on the same machine.

    pip install toppra==0.6.10
    python tests/toppra/time_toppra.py ../shared/anchors/instances --filter kin_n6_N500 --repeats 30

Phases, medians and worst cases in microseconds, as `toptrack bench` names them: `setup` builds
the constraints and the algorithm object (toppra evaluates the constraint coefficients at the
gridpoints there), `solve` is `compute_parameterization` (controllable sets backward, then the
greedy forward pass). Also checks that the answer is the anchor's reference answer (x within
1e-9 relative to max x), so that the timed work is the anchored one.
"""

import argparse
import json
import pathlib
import statistics
import time

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint as constraint


def build(inst):
    """The toppra problem of an anchor instance (collocation, seidel)."""
    path = toppra.SplineInterpolator(
        inst["ss_waypoints"], inst["waypoints"], bc_type="not-a-knot"
    )
    vel = constraint.JointVelocityConstraint(np.array(inst["vlim"]))
    acc = constraint.JointAccelerationConstraint(
        np.array(inst["alim"]),
        discretization_scheme=constraint.DiscretizationType.Collocation,
    )
    grid = np.linspace(0.0, 1.0, inst["N"] + 1)
    return toppra.algorithm.TOPPRA(
        [vel, acc], path, gridpoints=grid, solver_wrapper="seidel"
    )


def stat(v):
    return {"median": statistics.median(v), "max": max(v)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("instances", type=pathlib.Path)
    ap.add_argument("--filter", default="")
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    files = sorted(
        f
        for f in args.instances.glob("kin_*.json")
        if not f.name.endswith(".toppra.json") and args.filter in f.name
    )
    if not files:
        raise SystemExit(f"no kin instances in {args.instances} matching {args.filter!r}")
    report = []
    for f in files:
        inst = json.loads(f.read_text())
        ref = json.loads(f.with_name(f.stem + ".toppra.json").read_text())["outputs"]["collocation"]
        setup, solve = [], []
        for rep in range(args.repeats + 3):
            t0 = time.perf_counter()
            algo = build(inst)
            t1 = time.perf_counter()
            _, sd, _ = algo.compute_parameterization(inst["sd_start"], inst["sd_end"])
            t2 = time.perf_counter()
            if rep >= 3:  # warm-up first
                setup.append((t1 - t0) * 1e6)
                solve.append((t2 - t1) * 1e6)
        x, x_ref = np.asarray(sd) ** 2, np.asarray(ref["x"])
        err = float(np.max(np.abs(x - x_ref)) / np.max(np.abs(x_ref)))
        if not err <= 1e-9:
            raise SystemExit(f"{inst['name']}: x differs from the reference by {err:.3g} (relative)")
        report.append(
            {"name": inst["name"], "dof": inst["dof"], "N": inst["N"], "scheme": "collocation",
             "setup_us": stat(setup), "solve_us": stat(solve), "x_rel_err": err}
        )
    print(json.dumps({"toppra": "python 0.6.10, seidel", "instances": report}, indent=1))


if __name__ == "__main__":
    main()
