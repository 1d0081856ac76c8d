"""The independent checker: it accepts the certifier's certificates and refuses every tampered one,
each with its reason named (exit 1), and what is no certificate at all (exit 2)."""

from __future__ import annotations

import copy
import json
from functools import cache

import numpy as np
import pytest
from conftest import EXAMPLES, hollow_dict

import fingerlift as fl
from fingerlift.certcheck import check, check_file, digest
from fingerlift.cli import main
from fingerlift.hollow.certify import Certifier, CertifyOptions, certify, certify_scenario
from fingerlift.hollow.cspace import HollowCSpace

PAIR = (22, 25)  # a placement of a 36-node ellipse with no path to any valid lift-off state
OTHER = (27, 33)  # another one, for swapping certificates
BUDGET = CertifyOptions(max_seconds=np.inf)


@cache
def ring():
    return fl.Scenario.from_dict(hollow_dict(object={"nodes": 36}))


def scenario(pair):
    sc = ring()
    pts = sc.outline
    return sc.replace(grasp={"fingers": [pts[pair[0]].tolist(), pts[pair[1]].tolist()]})


@cache
def certificate(pair=PAIR) -> str:
    """The certificate of ``pair`` (as JSON text)."""
    v, _, _ = certify_scenario(scenario(pair), BUDGET)
    assert v.verdict == "unreachable", v.reason
    return json.dumps(v.certificate.to_json())


def data(pair=PAIR):
    return json.loads(certificate(pair))


def redigest(d):
    d["digest"] = digest(d)
    return d


def refused(d, reason):
    ok, msg = check(d)
    assert not ok and reason in msg, msg


def test_accepts_the_certifier_certificate():
    ok, msg = check(data())
    assert ok, msg
    assert "however far the fingers move" in msg and "[22, 25]" in msg  # the checker's own claim


def scale(d, key, factor):
    """Every number of model[key] times factor."""
    d["model"][key] = (np.asarray(d["model"][key]) * factor).tolist()
    return d


# -- edits that leave the digest stale: refused by the binding --------------------------------
STALE = {
    "C1 x (1 + 1e-9)": lambda d: scale(d, "C1", 1 + 1e-9),
    "C1 x (1 + 1e-3)": lambda d: scale(d, "C1", 1 + 1e-3),
    "L x (1 + 1e-9)": lambda d: scale(d, "L", 1 + 1e-9),
    "L x (1 + 1e-3)": lambda d: scale(d, "L", 1 + 1e-3),
    "C2 x (1 + 1e-9)": lambda d: scale(d, "C2", 1 + 1e-9),
    "J x (1 + 1e-3)": lambda d: scale(d, "J", 1 + 1e-3),
    "E": lambda d: d["scenario"]["material"].update(young=2 * d["scenario"]["material"]["young"]),
    "a finger": lambda d: d["placement"].update(fingers=[21, 25]),
    "the scenario text": lambda d: d["scenario"].update(name="another ring"),
    "a cell": lambda d: d["kept"].__setitem__(0, [d["kept"][0][0], *d["kept"][1][1:]]),
    "the digest": lambda d: d.update(digest="0" * 64),
}
# every coefficient family at both scales (those above included): the model's and the cells' coordinates
for _key in ("C1", "C2", "J", "n", "L", "weight"):
    for _e in ("1e-9", "1e-3"):
        STALE.setdefault(f"{_key} x (1 + {_e})", lambda d, key=_key, f=1 + float(_e):
                         d["model"].update({key: (np.asarray(d["model"][key]) * f).tolist()}))
for _key in ("P", "q_goal", "U"):
    for _e in ("1e-9", "1e-3"):
        STALE[f"{_key} x (1 + {_e})"] = lambda d, key=_key, f=1 + float(_e): d.update(
            {key: (np.asarray(d[key]) * f).tolist()})


@pytest.mark.parametrize("edit", list(STALE))
def test_refuses_edits_with_a_stale_digest(edit):
    d = data()
    STALE[edit](d)
    if edit == "the digest":
        assert d["digest"] != data()["digest"]
    refused(d, "digest mismatch")


def test_refuses_another_placements_certificate():
    """The certificate of another placement, its scenario and placement swapped for this one's."""
    d, mine = data(OTHER), data()
    d["scenario"], d["placement"] = mine["scenario"], mine["placement"]
    refused(d, "digest mismatch")
    refused(redigest(d), "model.C1 is not the scenario's")  # what the checker derives from the ring


def test_refuses_a_forged_certificate_for_a_placement_the_project_plans():
    """This certificate, relabelled as the shipped example's own placement (which plans straight)."""
    sc = ring()  # its own fingers plan with a straight squeeze
    assert certify_scenario(sc)[0].verdict == "reachable"
    d = data()
    d["scenario"] = sc.to_dict()
    d["placement"]["fingers"] = list(sc.finger_nodes)
    refused(redigest(d), "model.C1 is not the scenario's")
    d["model"], d["nodes"] = _model_of(sc), sc.outline.tolist()  # its own model as well
    ok, msg = check(redigest(d))
    assert not ok and ("not proven invalid" in msg or "the start's group" in msg), msg


def _model_of(sc):
    from fingerlift.hollow.certify import reduced_model

    m = reduced_model(HollowCSpace.of(sc))
    return {k: np.asarray(v).tolist() if not isinstance(v, float) else v for k, v in m.items()}


# -- edits with the digest recomputed: refused by what the checker derives itself --------------
def _kept_removed(d):
    d["removed"].append([*d["kept"].pop(), 0, 0, 1.0])  # a kept cell (holding rest or valid states) claimed invalid


def _extra_constraint(d):
    lev, i, j, k = d["kept"].pop()
    d["removed"].append([lev, i, j, k, 8, 8, 1.0])  # a ninth constraint


def _goal_away(d):
    d["q_goal"] = (np.asarray(d["q_goal"]) * 1e3).tolist()


SEMANTIC = {
    "C1 x (1 + 1e-3)": (lambda d: scale(d, "C1", 1 + 1e-3), "model.C1 is not the scenario's"),
    "L x (1 + 1e-3)": (lambda d: scale(d, "L", 1 + 1e-3), "model.L is not the scenario's"),
    "C2 x (1 + 1e-3)": (lambda d: scale(d, "C2", 1 + 1e-3), "model.C2 is not the scenario's"),
    "J x (1 + 1e-3)": (lambda d: scale(d, "J", 1 + 1e-3), "model.J is not the scenario's"),
    "E": (lambda d: d["scenario"]["material"].update(young=2 * d["scenario"]["material"]["young"]),
          "model.C1 is not the scenario's"),
    "the wall": (lambda d: d["scenario"]["object"].update(wall=1.1 * d["scenario"]["object"]["wall"]),
                 "is not the scenario's"),
    "a node x (1 + 1e-3)": (lambda d: d["nodes"][9].__setitem__(1, d["nodes"][9][1] * (1 + 1e-3)),
                            "is not the scenario's"),
    "a finger": (lambda d: d["placement"].update(fingers=[21, 25]), "finger 1 is not the node nearest"),
    "the finger points": (lambda d: d["scenario"]["grasp"].update(fingers=[d["nodes"][20], d["nodes"][25]]),
                          "finger 1 is not the node nearest"),
    "a support": (lambda d: d["placement"].update(supports=[d["placement"]["supports"][0], 3]),
                  "does not rest on its two supports"),
    "mu": (lambda d: d["scenario"]["grasp"].update(mu=0.7), "grasp.mu is not the model's mu"),
    "kappa": (lambda d: d["scenario"]["grasp"].update(kappa=0.8), "grasp.kappa is not the model's kappa"),
    "model mu": (lambda d: d["model"].update(mu=0.7), "grasp.mu is not the model's mu"),
    "the node count": (lambda d: d["placement"].update(nodes=121), "node count"),
    "rtol": (lambda d: d.update(rtol=-1.0), "rtol is not the documented"),
    "rtol x 10": (lambda d: d.update(rtol=1e-8), "rtol is not the documented"),
    "the box": (lambda d: d.update(box=10 * d["box"]), "half_width is smaller"),
    "the box and half_width": (lambda d: d.update(box=10 * d["box"], half_width=10 * d["half_width"]),
                               "the cells do not cover the box"),
    "half_width": (lambda d: d.update(half_width=d["half_width"] / 10), "half_width is smaller"),
    "the goal outside the box": (_goal_away, "half_width is smaller"),
    "a negative support force at rest": (lambda d: d["model"].update(J=[-d["model"]["J"][0], d["model"]["J"][1]]),
                                         "model.J is not the scenario's"),
    "n x (1 + 1e-3)": (lambda d: scale(d, "n", 1 + 1e-3), "model.n is not the scenario's"),
    "the weight": (lambda d: d["model"].update(weight=2 * d["model"]["weight"]), "model.weight is not"),
    "the density": (lambda d: d["scenario"]["material"].update(density=2000.0), "model.J is not the scenario's"),
    "a missing cell": (lambda d: d["removed"].pop(len(d["removed"]) // 2), "a cell is missing"),
    "an overlapping cell": (lambda d: d["kept"].append([d["kept"][0][0] + 1, *(2 * x for x in d["kept"][0][1:])]),
                            "lies inside cell"),
    "the whole region as one more cell": (lambda d: d["kept"].append([0, 0, 0, 0]), "lies inside cell [0, 0, 0, 0]"),
    "an octant as one more cell": (lambda d: d["removed"].append([1, 1, 0, 1, 0, 1, 0.5]),
                                   "lies inside cell [1, 1, 0, 1]"),
    "a kept cell claimed removed": (_kept_removed, "not proven invalid"),
    "an added constraint": (_extra_constraint, "there are 8 constraints"),
    "a lambda": (lambda d: d["removed"][0].__setitem__(6, 1.5), "is not in [0, 1]"),
    "the label": (lambda d: d.update(verdict="reachable"), "verdict 'reachable'"),
    "the claim": (lambda d: d.update(claim=d["claim"].replace("however far", "as far as")), "the claim is not"),
    "the model": (lambda d: d.update(mechanics="nonlinear"), "not certifiable: mechanics 'nonlinear'"),
    "the scenario's model": (lambda d: d["scenario"]["mechanics"].update(model="nonlinear"),
                             "mechanics model 'nonlinear' is not certifiable"),
    "a solid": (lambda d: d.update(kind="solid"), "not certifiable: kind 'solid'"),
    "a 3-D object": (lambda d: d["scenario"]["object"].update(kind="solid3d"), "object kind 'solid3d'"),
    "another table model": (lambda d: d.update(table="glued"), "not certifiable: table model 'glued'"),
    "no scenario": (lambda d: d.update(scenario=None), "no scenario"),
    "a finger on a support": (lambda d: d["placement"].update(fingers=[d["placement"]["supports"][0], 25]),
                              "four distinct nodes"),
    "an outside proof in a global claim": (lambda d: d["removed"][0].__setitem__(slice(4, 7), [-1, 0, 1]),
                                           "proves nothing for a global claim"),
    "the start's group joined to the line": (lambda d: (d["kept"].extend(c[:4] for c in d["removed"]),
                                                        d.update(removed=[])), "the start's group"),
}


@pytest.mark.parametrize("edit", list(SEMANTIC))
def test_refuses_edits_with_a_fresh_digest(edit):
    d = data()
    change, reason = SEMANTIC[edit]
    change(d)
    refused(redigest(d), reason)


def test_at_least_twenty_distinct_edits():
    assert len(STALE) + len(SEMANTIC) + 1 >= 20


def test_refuses_a_certificate_without_its_scenario():
    """certify() without a scenario writes a certificate the checker does not accept as proof."""
    sc = scenario(PAIR)
    v = certify(HollowCSpace.of(sc), options=BUDGET)
    assert v.verdict == "unreachable"
    refused(v.certificate.to_json(), "no scenario")


def test_table_model_nodes():
    """Under the 'nodes' table model the certifier proves nothing here: the node beside a support
    sinks below the table on the start's cells (the two table models differ there), so 'unknown'
    with the reason."""
    sc = scenario(PAIR)
    bound = sc.to_dict()
    bound["mechanics"]["table"] = "nodes"
    v = Certifier(HollowCSpace.of(sc), None, BUDGET, bound, table="nodes").run()
    assert v.verdict == "unknown" and v.reason.startswith("not certifiable: under the 'nodes' table model node")
    with pytest.raises(ValueError):
        Certifier(HollowCSpace.of(sc), None, BUDGET, bound, table="glued")


def test_the_scenario_table_model_reaches_the_certifier():
    """``[mechanics] table = "nodes"`` is handed down: certify_scenario (and so ``fingerlift
    certify``) and a failed plan run the certifier under the scenario's table model, which here
    cannot prove the placement (a node sinks below the table on the start's cells)."""
    sc = scenario(PAIR).replace(mechanics={"table": "nodes"}, planner={"max_iterations": 200})
    v, _, _ = certify_scenario(sc, BUDGET)
    assert v.verdict == "unknown" and "under the 'nodes' table model node" in v.reason
    plan = fl.plan(sc, seed=1)
    assert not plan.feasible and plan.certificate is not None
    assert plan.certificate.verdict == "unknown"
    assert "certifier: unknown (not certifiable: under the 'nodes' table model" in plan.reason
    assert plan.to_json()["certificate"]["verdict"] == "unknown"


def test_the_checker_proves_the_nodes_heights():
    """A 'nodes' certificate: heights that stay above the table on the start's group are accepted,
    one that dips below is refused, and a missing row is refused."""
    d = data()
    d["table"] = "nodes"
    d["scenario"]["mechanics"]["table"] = "nodes"
    sup = d["placement"]["supports"]
    rows = [[k, 0.01, 0.0, 0.0, 0.0] for k in range(d["placement"]["nodes"]) if k not in sup]
    d["heights"] = rows
    d["claim"] = data()["claim"]
    ok, msg = check(redigest(d))
    assert ok and "nodes table model" in msg, msg
    d["heights"] = [list(r) for r in rows]
    d["heights"][3][2] = -1.0  # dips 1 m per m of q_0: below the table somewhere near rest
    refused(redigest(d), "may reach below the table")
    d["heights"] = rows[1:]
    refused(redigest(d), "one row per node")


def test_file_and_command_line(tmp_path):
    good = tmp_path / "certificate.json"
    good.write_text(certificate())
    assert check_file(good)[0] == 0
    assert main(["check-certificate", str(good)]) == 0
    bad = tmp_path / "tampered.json"
    d = data()
    d["removed"].pop()
    bad.write_text(json.dumps(redigest(d)))
    assert main(["check-certificate", str(bad)]) == 1
    empty = tmp_path / "empty.json"
    d = data()
    d["kept"], d["removed"] = [], []
    empty.write_text(json.dumps(redigest(d)))
    assert main(["check-certificate", str(empty)]) == 2  # no cells: not a certificate
    junk = tmp_path / "junk.json"
    junk.write_text("{not json")
    assert main(["check-certificate", str(junk)]) == 2
    assert main(["check-certificate", str(tmp_path / "missing.json")]) == 2
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "fingerlift-certificate/2", "U": 3}))
    assert check_file(other)[0] in (1, 2)
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"format": "fingerlift-certificate/1"}))
    assert check_file(old)[0] == 2


def test_independent_of_the_package():
    """The checker imports only the standard library and python-flint (its balls)."""
    import ast
    import inspect

    import fingerlift.certcheck as cc

    tree = ast.parse(inspect.getsource(cc))
    names = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    names |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level == 0}
    assert names <= {"json", "sys", "math", "fractions", "hashlib", "flint", "__future__"}
    assert not any(isinstance(n, ast.ImportFrom) and n.level > 0 for n in ast.walk(tree))


def test_certify_command(tmp_path):
    path = tmp_path / "fail.toml"
    text = (EXAMPLES / "ellipse_hollow.toml").read_text()
    pts = fl.load_scenario(EXAMPLES / "ellipse_hollow.toml").outline
    f1, f2 = pts[7].tolist(), pts[15].tolist()  # the shipped ellipse's placement (7, 15): no path at all
    text = text.replace("fingers = [[-0.082, 0.057], [0.082, 0.057]]", f"fingers = [{list(f1)}, {list(f2)}]")
    path.write_text(text)
    assert main(["certify", str(path), "--out", str(tmp_path / "out"), "--max-seconds", "600"]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["verdict"] == "unreachable"
    assert main(["check-certificate", str(tmp_path / "out" / "certificate.json")]) == 0
    assert main(["certify", str(path), "--out", str(tmp_path / "o2"), "--box", "-1"]) == 2


def test_integer_bounds_are_the_rational_ones():
    """IntForm.below decides as the exact rational bound does (away from its 2^E rounding), on random
    forms and dyadic cells; and never says 'below' where the rational bound is not below."""
    from fractions import Fraction as F

    from fingerlift.certcheck import IntForm, upper_bound

    rng = np.random.default_rng(11)
    agree = 0
    for _ in range(300):
        Q = [[F(float(x)) for x in row] for row in rng.normal(size=(3, 3)) * 10.0 ** rng.integers(-6, 6)]
        Q = [[(Q[i][k] + Q[k][i]) / 2 for k in range(3)] for i in range(3)]
        b = [F(float(x)) for x in rng.normal(size=3)]
        c = F(float(rng.normal()))
        level = int(rng.integers(0, 30))
        ijk = [int(x) for x in rng.integers(0, 1 << level, 3)]
        h = F(1, 1 << level)
        m = [-1 + (2 * x + 1) * h for x in ijk]
        up = upper_bound(Q, b, c, m, h)
        for limit in (up * (1 + F(1, 10**6)) + F(1, 10**6), up - abs(up) * F(1, 10**6) - F(1, 10**6)):
            said = IntForm(Q, b, c, F(0), limit).below(level, ijk)
            assert said == (up < limit)
            agree += 1
    assert agree == 600


def test_a_kept_cell_claimed_removed_by_any_one_constraint_is_refused():
    """A combination lambda g_j + (1 - lambda) g_k with lambda = 0 is g_k alone: for every
    constraint k, claiming a kept cell (it holds valid states) invalid by it is refused as not
    proven (the checker weighs each term of the combination, the constant terms too)."""
    base = data()
    for k in range(8):
        d = copy.deepcopy(base)
        d["removed"].append([*d["kept"].pop(), k, k, 0.0])
        refused(redigest(d), "not proven invalid")


def test_heights_are_weighed_in_the_certificates_coordinates():
    """'nodes' heights h0 + s . q (q = P w, the certificate's region map) are checked on the cells
    themselves: a row whose least value on a cell holding rest (computed here from the documented
    cell boxes, w in m +- 2^-lev) is negative is refused, whatever its slope; rows that stay >= 0
    on the whole region |w_i| <= 1 (h0 >= sum_i |s_i| sum_k |P_ik|) are accepted."""
    base = data()
    P = np.array(base["P"])
    sup = base["placement"]["supports"]
    nodes = [k for k in range(base["placement"]["nodes"]) if k not in sup]

    def boxes_at_rest():
        for lev, *ijk in (c[:4] for c in base["kept"]):
            h = 2.0**-lev
            m = -1 + (2 * np.array(ijk) + 1) * h
            if np.all(np.abs(m) <= h):
                yield m, h

    rest = list(boxes_at_rest())
    assert rest
    rng = np.random.default_rng(20261222)
    for _ in range(3):
        slopes = rng.normal(size=(len(nodes), 3))
        high = [[k, float(np.abs(s) @ np.abs(P).sum(axis=1) * (1 + 1e-6)), *map(float, s)]
                for k, s in zip(nodes, slopes)]
        d = copy.deepcopy(base)
        d["table"] = d["scenario"]["mechanics"]["table"] = "nodes"
        d["heights"] = high
        ok, msg = check(redigest(d))
        assert ok, msg
        s = slopes[0]
        least = min(float(s @ P @ m - h * np.abs(P.T @ s).sum()) for m, h in rest)  # of s . q on the rest cells
        assert least < 0
        d["heights"] = [[nodes[0], -0.5 * least, *map(float, s)], *high[1:]]
        refused(redigest(d), "may reach below the table")


BOUNDED = (16, 23)  # a placement whose proof is bounded: a valid lift-off state is reachable beyond the box


@cache
def bounded_certificate() -> str:
    v, _, _ = certify_scenario(scenario(BOUNDED), BUDGET)
    assert v.verdict == "unreachable_within", v.reason
    return json.dumps(v.certificate.to_json())


def test_a_cell_claimed_outside_the_box_must_lie_wholly_outside_it():
    """A bounded proof (unreachable_within) removes cells that lie outside the box |q_i| <= half_width.
    Its certificate is accepted; a cell whose centre lies beyond a face of the box but which reaches
    back inside (on the cell's box w = m +- h, the q = P w of that axis spans half_width) cannot be
    claimed outside: refused."""
    base = json.loads(bounded_certificate())
    ok, msg = check(base)
    assert ok, msg
    P, half = np.array(base["P"]), base["half_width"]
    best, score = None, 0.0
    for n, (lev, *ijk) in enumerate(c[:4] for c in base["removed"]):
        h = 2.0**-lev
        q = P @ (-1 + (2 * np.array(ijk) + 1) * h)
        for axis in range(3):
            reach = h * np.abs(P[axis]).sum()  # how far q_axis varies from the centre on the cell
            for sign in (1, -1):
                inside = 1 - (sign * q[axis] - half) / reach  # the cell's part inside the box, in reaches
                if 0 < inside < 1 and min(inside, 1 - inside) > score:
                    best, score = (n, axis, sign), min(inside, 1 - inside)
    assert best is not None and score > 0.2
    n, axis, sign = best
    d = copy.deepcopy(base)
    d["removed"][n][4:] = [-1, axis, sign]
    refused(redigest(d), "is not outside the box")
