"""A hand-made plan.json of a 3-D object: the sponge block example, squeezed and lifted straight.

The plan follows the interfaces of 3-D objects: ``kind = "solid3d"``, the path's rows the six
fingertip-centre displacements (finger 1 x, y, z, finger 2 x, y, z) from ``finger_centres``, the
scenario in ``scenario_input`` (here on a coarse mesh, so that an engine replays it in seconds).
The path squeezes both fingertips into the end faces by ``squeeze`` and then lifts them by
``lift``; it carries no replayed states (the engines' comparison then has no prediction of ours).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

import fingerlift as fl

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def sponge_plan(folder: Path, squeeze: float = 5e-4, lift: float = 3e-3, max_edge: float = 0.025) -> Path:
    """Write the plan folder (its plan.json) and return it.

    Parameters
    ----------
    squeeze : float
        How far each fingertip moves into its end face (m).
    lift : float
        How far both then rise (m).
    max_edge : float
        The mesh's largest tetrahedron edge (m).
    """
    sc = fl.load_scenario(EXAMPLES / "solid3d" / "sponge_block.toml")
    data = sc.to_dict()
    data["object"]["max_edge"] = max_edge
    sc = fl.Scenario.from_dict(data)
    centres = np.asarray(sc.finger_centres, float)
    inward = -np.sign(centres[:, 0])  # finger 1 on the left moves +x, finger 2 -x
    sq = np.concatenate([[inward[0] * squeeze, 0, 0], [inward[1] * squeeze, 0, 0]])
    up = np.array([0, lift, 0, 0, lift, 0])
    path = [np.zeros(6), sq, sq + up]
    plan = {"kind": "solid3d", "scenario": sc.name, "scenario_input": data, "feasible": True, "reason": None,
            "mu": sc.spec.grasp.mu, "kappa": sc.spec.grasp.kappa, "finger_radius": sc.spec.grasp.finger_radius,
            "finger_centres": centres.tolist(), "goal": path[-1].tolist(),
            "rrt_path": [p.tolist() for p in path], "path": [p.tolist() for p in path], "states": [],
            "straight": {"feasible": False, "first_violation": None, "reason": "hand-made plan"}}
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "plan.json").write_text(json.dumps(plan), encoding="utf-8")
    return folder
