"""Records Pinocchio's dynamics for the published URDFs in robots/ (from example-robot-data: the
UR5, the xArm7, the Panda with its two-finger gripper, a tree, and the Allegro right hand, a
four-finger tree)
into real_robots_pinocchio.json: mass matrix, nonlinear effects, gravity, RNEA and ABA at 25 random
states, and a 1 s RK4 run.

Joint vectors are in Pinocchio's order (`joints`); the test maps them by name to sim-plant's
(depth-first in URDF order). The Panda's second finger `<mimic>`s the first, which sim-plant
refuses: like Pinocchio's default (mimic=False) both fingers are read as independent joints, with the
<mimic> element removed from the text (the committed file is the published one).

Run: python3 make_real_pinocchio.py   (needs `pip install pin==4.1.0`)
"""

import json
import math
import os
import re

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))

# (file under robots/, friction in the 1 s run). The URDF damping of the xArm7 (2 N m s/rad on its
# 0.17 kg wrist) and of the Allegro hand (up to 10 N m s/rad on 1e-6 kg m^2 fingertips) makes RK4
# at 1 ms diverge, in Pinocchio as in sim-plant (which refuses it, see real_robots.rs): their runs
# are undamped.
ROBOTS = [
    ("ur5/ur5_robot.urdf", "viscous"),
    ("xarm7/xarm7.urdf", "none"),
    ("panda/panda.urdf", "viscous"),
    ("allegro_hand/allegro_right_hand.urdf", "none"),
]


def without_mimic(xml):
    """The URDF text with every <mimic .../> element removed."""
    return re.sub(r"<mimic[^>]*/>", "", xml)


def record(path, friction):
    with open(os.path.join(HERE, "robots", path)) as f:
        model = pin.buildModelFromXML(without_mimic(f.read()))
    assert model.nq == model.nv, "only 1-dof joints with one coordinate"
    data = model.createData()
    names = [model.names[i] for i in range(1, model.njoints)]
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    rng = np.random.default_rng(20261224)
    samples = []
    for _ in range(25):
        q = rng.uniform(lower, upper)
        dq = rng.uniform(-2.0, 2.0, model.nv)
        ddq = rng.uniform(-4.0, 4.0, model.nv)
        tau = rng.uniform(-3.0, 3.0, model.nv)
        m = pin.crba(model, data, q).copy()
        # crba fills the upper triangle: symmetrise.
        m = np.triu(m) + np.triu(m, 1).T
        samples.append(
            {
                "q": q.tolist(),
                "dq": dq.tolist(),
                "ddq": ddq.tolist(),
                "tau": tau.tolist(),
                "mass_matrix": m.tolist(),
                "nonlinear": pin.nonLinearEffects(model, data, q, dq).tolist(),
                "gravity": pin.computeGeneralizedGravity(model, data, q).tolist(),
                "inverse_dynamics": pin.rnea(model, data, q, dq, ddq).tolist(),
                "forward_dynamics": pin.aba(model, data, q, dq, tau).tolist(),
            }
        )

    h = 1e-3
    damping = model.damping.copy() if friction == "viscous" else np.zeros(model.nv)
    q0 = 0.5 * (lower + upper)
    # Gravity compensation at q0 plus a sinusoid of 2 rad/s^2 (or m/s^2) through each joint's
    # own inertia at q0: every joint moves, none far.
    offset = pin.computeGeneralizedGravity(model, data, q0).copy()
    m0 = pin.crba(model, data, q0)
    amplitude = 2.0 * np.diag(m0).copy()

    def torque(t):
        k = np.arange(model.nv)
        return offset + amplitude * np.sin(2.0 * math.pi * (0.5 + 0.3 * k) * t + 0.7 * k)

    def accel(q, v, tau):
        return pin.aba(model, data, q, v, tau - damping * v)

    q, v = q0.copy(), np.zeros(model.nv)
    states = [{"t": 0.0, "q": q.tolist(), "dq": v.tolist()}]
    for step in range(1000):
        tau = torque(step * h)
        k1 = accel(q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * k1
        k2 = accel(q2, v2, tau)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * k2
        k3 = accel(q3, v3, tau)
        q4, v4 = q + h * v3, v + h * k3
        k4 = accel(q4, v4, tau)
        q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (step + 1) % 10 == 0:
            states.append({"t": (step + 1) * h, "q": q.tolist(), "dq": v.tolist()})
    return {
        "urdf": "robots/" + path,
        "joints": names,
        "gravity": model.gravity.linear.tolist(),
        "damping": model.damping.tolist(),
        "samples": samples,
        "simulation": {
            "description": "RK4, h = 1 ms, 1 s, torque held per step, tau_k(t) = offset_k + amplitude_k "
            "sin(2 pi (0.5 + 0.3 k) t + 0.7 k) for joint k (0-based, Pinocchio's order), offset = g(q0), "
            "amplitude = 2 M_kk(q0), start at rest at q0 = the middle of the limits, "
            "ABA(q, dq, tau - damping dq) with the URDF damping (friction viscous) or none, states every 10 ms",
            "friction": friction,
            "q0": q0.tolist(),
            "offset": offset.tolist(),
            "amplitude": amplitude.tolist(),
            "states": states,
        },
    }


out = {
    "produced_by": "Pinocchio " + pin.__version__ + " (make_real_pinocchio.py)",
    "conventions": "joint vectors in the order of `joints` (Pinocchio's); mass_matrix row-major, symmetric",
    "robots": [record(path, friction) for path, friction in ROBOTS],
}
with open(os.path.join(HERE, "real_robots_pinocchio.json"), "w") as f:
    json.dump(out, f)
print("wrote real_robots_pinocchio.json")
