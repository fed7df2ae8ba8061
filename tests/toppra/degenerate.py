"""toppra's answers on the degenerate instances of tests/data/degenerate (see
tests/examples/degenerate_instances.rs): for each `<name>.json` writes `<name>.toppra.json` in
the anchors' reference format (per scheme: x, u, K, duration), or the scheme's failure.

    pip install toppra==0.6.10
    python3 tests/toppra/degenerate.py tests/data/degenerate

The path is the instance's piecewise cubic (scipy's PPoly, from its coefficients), wrapped as a
toppra geometric path; limits, grid and solver as for the anchors (seidel).
"""

import json
import pathlib
import sys

import numpy as np
import scipy.interpolate
import toppra
import toppra.algorithm
import toppra.constraint as constraint
import toppra.interpolator


class PPolyPath(toppra.interpolator.AbstractGeometricPath):
    """A scipy PPoly (breakpoints, coeffs[k][seg][j]) as a toppra path."""

    def __init__(self, breakpoints, coeffs):
        self.pp = scipy.interpolate.PPoly(np.asarray(coeffs), np.asarray(breakpoints))
        self.d1 = self.pp.derivative(1)
        self.d2 = self.pp.derivative(2)
        self._dof = np.asarray(coeffs).shape[2]

    def __call__(self, path_positions, order=0):
        f = (self.pp, self.d1, self.d2)[order]
        return f(np.asarray(path_positions))

    @property
    def dof(self):
        return self._dof

    @property
    def path_interval(self):
        return np.array([self.pp.x[0], self.pp.x[-1]])

    @property
    def waypoints(self):
        return None


def solve(inst, scheme):
    path = PPolyPath(inst["spline"]["breakpoints"], inst["spline"]["coeffs"])
    vel = constraint.JointVelocityConstraint(np.array(inst["vlim"]))
    dt = {"collocation": constraint.DiscretizationType.Collocation,
          "interpolation": constraint.DiscretizationType.Interpolation}[scheme]
    acc = constraint.JointAccelerationConstraint(np.array(inst["alim"]), discretization_scheme=dt)
    grid = np.linspace(0.0, 1.0, inst["N"] + 1)
    algo = toppra.algorithm.TOPPRA([vel, acc], path, gridpoints=grid, solver_wrapper="seidel")
    try:
        sdd, sd, v, K = algo.compute_parameterization(inst["sd_start"], inst["sd_end"], return_data=True)
    except Exception as e:  # toppra raises on some degenerate inputs
        return {"return_code": f"exception: {type(e).__name__}: {e}"}
    if sd is None or np.any(np.isnan(sd)):
        return {"return_code": str(algo.problem_data.return_code)}
    x = np.asarray(sd) ** 2
    mean = 0.5 * (np.asarray(sd)[1:] + np.asarray(sd)[:-1])
    with np.errstate(divide="ignore"):
        duration = float(np.sum(np.diff(grid) / mean))
    return {
        "return_code": "Ok",
        "solver_wrapper": "seidel",
        "discretization": scheme,
        "x": x.tolist(),
        "u": np.asarray(sdd).tolist(),
        "K": np.asarray(K).tolist(),
        "duration": duration,
    }


def main():
    d = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "tests/data/degenerate")
    files = sorted(f for f in d.glob("*.json") if not f.name.endswith(".toppra.json"))
    failed = 0
    for f in files:
        inst = json.loads(f.read_text())
        outputs = {s: solve(inst, s) for s in ("collocation", "interpolation")}
        failed += sum(o["return_code"] != "Ok" for o in outputs.values())
        ref = {"instance": inst["name"], "toppra_version": "0.6.10", "outputs": outputs}
        f.with_name(f.stem + ".toppra.json").write_text(json.dumps(ref))
        codes = {s: o["return_code"] for s, o in outputs.items()}
        print(inst["name"], codes)
    print(f"{len(files)} instances, {failed} scheme runs toppra did not solve")


if __name__ == "__main__":
    main()
