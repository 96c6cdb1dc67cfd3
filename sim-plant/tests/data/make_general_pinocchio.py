"""Records Pinocchio's dynamics for general5.urdf (rotated joint frames, unaligned and unnormalised
axes, full inertia tensors with rotated inertial frames, fixed joints before, inside and after the
chain) in the schema of dynamics_pinocchio.json, into general5_pinocchio.json.

Run: python3 make_general_pinocchio.py   (needs `pip install pin==4.1.0`)
"""

import json
import math
import os

import numpy as np
import pinocchio as pin

HERE = os.path.dirname(os.path.abspath(__file__))


def record(urdf):
    model = pin.buildModelFromUrdf(os.path.join(HERE, urdf))
    data = model.createData()
    names = [model.names[i] for i in range(1, model.njoints)]
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    rng = np.random.default_rng(20261212)
    samples = []
    for _ in range(25):
        q = rng.uniform(lower, upper)
        dq = rng.uniform(-3.0, 3.0, model.nv)
        ddq = rng.uniform(-5.0, 5.0, model.nv)
        tau = rng.uniform(-5.0, 5.0, model.nv)
        samples.append(
            {
                "q": q.tolist(),
                "dq": dq.tolist(),
                "ddq": ddq.tolist(),
                "tau": tau.tolist(),
                "mass_matrix": pin.crba(model, data, q).copy().tolist(),
                "nonlinear": pin.nonLinearEffects(model, data, q, dq).tolist(),
                "gravity": pin.computeGeneralizedGravity(model, data, q).tolist(),
                "inverse_dynamics": pin.rnea(model, data, q, dq, ddq).tolist(),
                "forward_dynamics": pin.aba(model, data, q, dq, tau).tolist(),
            }
        )
    # The mass matrix from crba is upper-triangular in Pinocchio: symmetrise.
    for s in samples:
        m = np.array(s["mass_matrix"])
        s["mass_matrix"] = (np.triu(m) + np.triu(m, 1).T).tolist()

    h = 1e-3
    damping = model.damping.copy()

    def accel(q, v, tau):
        return pin.aba(model, data, q, v, tau - damping * v)

    def torque(t):
        return np.array(
            [2.0 * math.sin(2.0 * math.pi * (0.5 + 0.3 * k) * t + 0.7 * k) / (1.0 + k) for k in range(model.nv)]
        )

    q = 0.5 * (lower + upper)
    v = np.zeros(model.nv)
    states = [{"t": 0.0, "q": q.tolist(), "dq": v.tolist()}]
    q0 = q.copy()
    for step in range(2000):
        tau = torque(step * h)
        k1v = accel(q, v, tau)
        q2, v2 = q + 0.5 * h * v, v + 0.5 * h * k1v
        k2v = accel(q2, v2, tau)
        q3, v3 = q + 0.5 * h * v2, v + 0.5 * h * k2v
        k3v = accel(q3, v3, tau)
        q4, v4 = q + h * v3, v + h * k3v
        k4v = accel(q4, v4, tau)
        q = q + h / 6.0 * (v + 2 * v2 + 2 * v3 + v4)
        v = v + h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
        if (step + 1) % 10 == 0:
            states.append({"t": (step + 1) * h, "q": q.tolist(), "dq": v.tolist()})
    return {
        "urdf": urdf,
        "joints": names,
        "gravity": model.gravity.linear.tolist(),
        "damping": damping.tolist(),
        "samples": samples,
        "simulation": {
            "description": "RK4, h = 1 ms, torque held per step, tau_k(t) = 2 sin(2 pi (0.5 + 0.3 k) t + 0.7 k) / (1 + k) "
            "for joint k (0-based), start at rest at the middle of the joint limits, ABA(q, dq, tau - damping * dq), "
            "states every 10 ms",
            "q0": q0.tolist(),
            "states": states,
        },
    }


out = {
    "produced_by": "Pinocchio " + pin.__version__ + " (make_general_pinocchio.py)",
    "conventions": "as dynamics_pinocchio.json",
    "robots": [record("general5.urdf")],
}
with open(os.path.join(HERE, "general5_pinocchio.json"), "w") as f:
    json.dump(out, f)
print("wrote general5_pinocchio.json")
