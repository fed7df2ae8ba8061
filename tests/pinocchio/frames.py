"""Reference frame kinematics from Pinocchio for `tests/tests/frame_kinematics.rs` (issue 18 item 1).

For each shipped robot (host-tools/models: the Denso VS-060, UR5e, Panda) and two frames fixed
to its links (the last link, offset 5 cm along its z axis, and a middle link with an arbitrary
offset; axes aligned with the link's), at seeded random joint states: the frame's placement in
the base (oMf), its spatial velocity and classical acceleration in the frame's own axes
(pinocchio.LOCAL). Run once, output committed:

    pip install pin numpy       # pinocchio 4.1.0 produced the committed file
    python3 tests/pinocchio/frames.py > tests/data/frames_pinocchio.json
"""

import json
import os
import sys

import numpy as np
import pinocchio as pin

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
ROBOTS = ["denso_vs060", "ur5e", "panda"]
STATES = 6


def moving_child_links(model):
    """The child link of each moving joint, in joint order (the link frames of the chain)."""
    links = []
    for j in range(1, model.njoints):
        body = [f for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY]
        links.append(body[0].name)
    return links


def main():
    rng = np.random.default_rng(0x18F2A3E)
    out = {"source": f"pinocchio {pin.__version__}", "robots": []}
    for name in ROBOTS:
        path = os.path.join(ROOT, "host-tools", "models", name + ".urdf")
        model = pin.buildModelFromUrdf(path)
        assert model.nq == model.nv, name
        links = moving_child_links(model)
        frames = [
            (len(links) - 1, [0.0, 0.0, 0.05]),
            (len(links) // 2, [0.1, -0.05, 0.02]),
        ]
        ids = []
        for k, (link, offset) in enumerate(frames):
            body = model.getFrameId(links[link])
            parent = model.frames[body]
            placement = parent.placement * pin.SE3(np.eye(3), np.array(offset))
            ids.append(
                model.addFrame(
                    pin.Frame(f"probe{k}", parent.parentJoint, body, placement, pin.FrameType.OP_FRAME)
                )
            )
        data = model.createData()
        lo = np.maximum(model.lowerPositionLimit, -np.pi)
        hi = np.minimum(model.upperPositionLimit, np.pi)
        cases = []
        for _ in range(STATES):
            q = rng.uniform(lo, hi)
            qd = rng.uniform(-2.0, 2.0, model.nv)
            qdd = rng.uniform(-5.0, 5.0, model.nv)
            pin.forwardKinematics(model, data, q, qd, qdd)
            pin.updateFramePlacements(model, data)
            for (link, offset), fid in zip(frames, ids):
                m = data.oMf[fid]
                v = pin.getFrameVelocity(model, data, fid, pin.LOCAL)
                a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL)
                cases.append(
                    {
                        "link": link,
                        "link_name": links[link],
                        "offset": offset,
                        "q": q.tolist(),
                        "qd": qd.tolist(),
                        "qdd": qdd.tolist(),
                        "position": m.translation.tolist(),
                        "rotation": m.rotation.tolist(),
                        "velocity_linear": v.linear.tolist(),
                        "velocity_angular": v.angular.tolist(),
                        "acceleration_linear": a.linear.tolist(),
                        "acceleration_angular": a.angular.tolist(),
                    }
                )
        out["robots"].append({"urdf": f"host-tools/models/{name}.urdf", "links": links, "cases": cases})
    json.dump(out, sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
