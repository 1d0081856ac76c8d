"""An independent checker of unreachability certificates, in exact rational arithmetic.

It shares no code with the search that wrote the certificate (only the standard library:
``json``, ``fractions``, ``hashlib``, ``sys``) and reads every float in the file as the exact
rational it denotes. It does not take the certificate's word for the constraints: it builds
them itself from the reduced model in the file (eqs. 4, 15, 16, 19 of the paper: finger forces
f = C1 Psi, normals a = n + L Psi, support forces C2 Psi + J) and the scenario's friction, and
checks, in this order (docs/certificates.md walks through each step):

0. the binding: the format, a linear hollow placement under the supports or nodes table model,
   the digest of the whole content, the embedded scenario (hollow, linear, its mu and kappa
   those of the model, its node count the placement's), rtol the documented 1e-9;
1. the model: U spans the complement of the common x translation, the cone scales are
   1 / (|n_i| W) to 1e-12, the start (rest) is valid (both support forces J >= 0);
2. the region: every q with |q_i| <= half_width has |(P^-1 q)_i| <= 1, half_width >= box |q_goal|,
   and the goal lies in the region;
3. the tiling: the kept and removed cells are dyadic cubes of [-1, 1]^3, none inside another,
   whose volumes add up to the whole;
4. every removed cell is invalid on its whole closed box: an exact upper bound of
   lambda g_j + (1 - lambda) g_k over it is < -rtol (1 + 1e-12) (then no point of it satisfies
   both g_j >= -rtol and g_k >= -rtol); for ``unreachable_within`` also cells that lie outside
   the box |q_i| <= half_width;
5. the lift-off line (both support forces zero), derived exactly: q_c + beta m with
   m = r1 x r2, r_k the rows of C2 U;
6. the start's group (kept cells joined to a cell holding rest by chains of cells touching at
   faces, edges or corners): for ``unreachable`` no cell of it meets the lift-off line or the
   region's boundary; for ``unreachable_within`` none meets the line's part inside the box;
   for the ``nodes`` table model every height row is >= 0 on every cell of it.

Then (docs/certificates.md): every continuous path of valid states from rest stays in the
start's group, which holds no valid lift-off state (and, for ``unreachable``, never reaches the
region's boundary, so no path leaves it). The claim printed is written here, from what was
checked.

:func:`check_file` returns (status, message); ``python -m fingerlift.certcheck FILE`` exits 0
when the certificate is valid, 1 when it is not, 2 when the file cannot be read as one.
"""

from __future__ import annotations

import hashlib
import json
import sys
from fractions import Fraction as F

FORMAT = "fingerlift-certificate/2"
RTOL = 1e-9  # the documented tolerance of every scaled constraint
SCALE_TOL = F(1, 10**12)  # how far the file's cone scales may be from 1 / (|n_i| W)
VERDICTS = ("unreachable", "unreachable_within")


class BadInput(ValueError):
    """The file is not a readable certificate."""


class Invalid(Exception):
    """The certificate is readable but does not prove its claim (the message says why)."""


def _num(x, what):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or x != x or x in (float("inf"), float("-inf")):
        raise BadInput(f"{what}: not a finite number")
    return F(x)


def _matrix(value, key, rows, cols):
    if not isinstance(value, list) or len(value) != rows or any(not isinstance(r, list) or len(r) != cols for r in value):
        raise BadInput(f"{key}: expected a {rows} x {cols} array")
    return [[_num(x, key) for x in r] for r in value]


def _vector(value, key, n):
    return _matrix([value], key, 1, n)[0]


def digest(data: dict) -> str:
    """SHA-256 (hex) of key-sorted compact JSON of every key but ``digest``."""
    body = {k: v for k, v in data.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
                          .encode("utf-8")).hexdigest()


def claim_text(verdict: str, half_width: float, box: float) -> str:
    """The claim a certificate makes, in words: written by the certifier, re-written and compared here."""
    if verdict == "unreachable":
        return ("no continuous path of valid states (every constraint >= -rtol) leads from rest to any valid "
                "lift-off state, however far the fingers move (linear model, planning coordinates)")
    return (f"no continuous path of valid states (every constraint >= -rtol) leads from rest to any valid "
            f"lift-off state while the fingers stay within {1e3 * half_width:.4g} mm of rest "
            f"(|q| <= {half_width:.6g} m, {box:g} |q_goal|; linear model, planning coordinates)")


def _inverse3(A):
    """Exact inverse of a 3 x 3 rational matrix (adjugate over the determinant)."""
    det = (A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0])
           + A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]))
    if det == 0:
        raise Invalid("P is singular")
    cof = [[(A[(i + 1) % 3][(j + 1) % 3] * A[(i + 2) % 3][(j + 2) % 3]
             - A[(i + 1) % 3][(j + 2) % 3] * A[(i + 2) % 3][(j + 1) % 3]) for j in range(3)] for i in range(3)]
    return [[cof[j][i] / det for j in range(3)] for i in range(3)]


def _cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dot(a, b):
    return sum(x * y for x, y in zip(a, b))


# -- 0, 1: the binding and the model -----------------------------------------------------------
def _binding(data):
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise BadInput(f"not a fingerlift certificate (format must be {FORMAT!r})")
    if data.get("digest") != digest(data):
        raise Invalid("digest mismatch: the content is not the one the certificate was issued for")
    if data.get("kind") != "hollow":
        raise Invalid(f"not certifiable: kind {data.get('kind')!r} (only hollow rings)")
    if data.get("mechanics") != "linear":
        raise Invalid(f"not certifiable: mechanics {data.get('mechanics')!r} (only the linear model)")
    if data.get("table") not in ("supports", "nodes"):
        raise Invalid(f"not certifiable: table model {data.get('table')!r}")
    if data.get("verdict") not in VERDICTS:
        raise Invalid(f"verdict {data.get('verdict')!r} is none of {', '.join(VERDICTS)}")
    sc, pl, model = data.get("scenario"), data.get("placement"), data.get("model")
    if not isinstance(sc, dict):
        raise Invalid("no scenario: the certificate is bound to no problem")
    if not isinstance(pl, dict) or not isinstance(model, dict):
        raise BadInput("placement, model: expected objects")
    obj, grasp, mech = (sc.get(k) if isinstance(sc.get(k), dict) else {} for k in ("object", "grasp", "mechanics"))
    if obj.get("kind") != "hollow":
        raise Invalid(f"scenario: object kind {obj.get('kind')!r} is not certifiable (only hollow rings)")
    if mech.get("model", "linear") != "linear":
        raise Invalid(f"scenario: mechanics model {mech.get('model')!r} is not certifiable (only linear)")
    if mech.get("table", "supports") != data.get("table"):
        raise Invalid("scenario: its table model is not the certificate's")
    for key in ("mu", "kappa"):
        if _num(grasp.get(key), f"scenario grasp.{key}") != _num(model.get(key), f"model.{key}"):
            raise Invalid(f"scenario: grasp.{key} is not the model's {key}")
    nodes = pl.get("nodes")
    if nodes != obj.get("nodes"):
        raise Invalid("placement: its node count is not the scenario's")
    idx = list(pl.get("fingers") or []) + list(pl.get("supports") or [])
    if len(idx) != 4 or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < nodes for i in idx) \
            or len(set(idx)) != 4:
        raise Invalid("placement: fingers and supports must be four distinct nodes of the ring")
    if _num(data.get("rtol"), "rtol") != F(RTOL):
        raise Invalid(f"rtol is not the documented {RTOL:g}")


def _model(data):
    """The eight constraints g_j(q) = q^T Q_j q + b_j . q + c_j in planning coordinates, exactly."""
    m = data["model"]
    C1, C2 = _matrix(m.get("C1"), "model.C1", 4, 4), _matrix(m.get("C2"), "model.C2", 2, 4)
    J, n = _vector(m.get("J"), "model.J", 2), _matrix(m.get("n"), "model.n", 2, 2)
    L, W = _matrix(m.get("L"), "model.L", 4, 4), _num(m.get("weight"), "model.weight")
    k = _num(m.get("mu"), "model.mu") * _num(m.get("kappa"), "model.kappa")
    scale = _vector(m.get("scale"), "model.scale", 2)
    U = _matrix(data.get("U"), "U", 4, 3)
    a = U[0][0]
    if not (a > 0 and U == [[a, 0, 0], [0, 1, 0], [-a, 0, 0], [0, 0, 1]]):
        raise Invalid("U does not span the complement of the fingers' common x translation")
    if not W > 0 or not k > 0:
        raise Invalid("the model's weight and kappa mu must be positive")
    for i in range(2):  # s_i |n_i| W within 1e-12 of 1, squared to stay rational
        t = scale[i] * scale[i] * (n[i][0] ** 2 + n[i][1] ** 2) * W * W
        if not (1 - SCALE_TOL) ** 2 <= t <= (1 + SCALE_TOL) ** 2:
            raise Invalid(f"model.scale[{i}] is not 1 / (|n_{i}| W)")
    if any(j < 0 for j in J):
        raise Invalid("the start is not valid: a support force at rest is negative")
    # in q: f = C1 U q, a = n + L U q
    CU = [[_dot(C1[r], [U[c][i] for c in range(4)]) for i in range(3)] for r in range(4)]
    LU = [[_dot(L[r], [U[c][i] for c in range(4)]) for i in range(3)] for r in range(4)]
    forms = []
    for i in range(2):
        fx, fy, lx, ly = CU[2 * i], CU[2 * i + 1], LU[2 * i], LU[2 * i + 1]
        nx, ny = n[i]

        def prod(f, l, nb):  # f . q times (nb + l . q): quadratic part f l^T (symmetrized), linear nb f
            return [[(f[r] * l[c] + f[c] * l[r]) / 2 for c in range(3)] for r in range(3)], [nb * x for x in f]

        xx, yy, xy, yx = prod(fx, lx, nx), prod(fy, ly, ny), prod(fx, ly, ny), prod(fy, lx, nx)
        dot = _add([(1, xx), (1, yy)])
        crs = _add([(1, xy), (-1, yx)])
        s = scale[i]
        for combo in (_add([(k * s, dot), (-s, crs)]), _add([(k * s, dot), (s, crs)]), _add([(s, dot)])):
            forms.append((combo[0], combo[1], F(0)))
    C2U = [[_dot(C2[r], [U[c][i] for c in range(4)]) for i in range(3)] for r in range(2)]
    for r in range(2):
        forms.append(([[F(0)] * 3 for _ in range(3)], [x / W for x in C2U[r]], J[r] / W))
    return forms, C2U, J, a


def _add(terms):
    """sum of w (Q, b) over terms."""
    Q = [[sum(w * t[0][r][c] for w, t in terms) for c in range(3)] for r in range(3)]
    b = [sum(w * t[1][r] for w, t in terms) for r in range(3)]
    return Q, b


def _in_w(forms, P):
    """The constraints in w (q = P w): Qw = P^T Q P, bw = P^T b."""
    out = []
    for Q, b, c in forms:
        QP = [[_dot(Q[r], [P[x][col] for x in range(3)]) for col in range(3)] for r in range(3)]
        Qw = [[sum(P[x][i] * QP[x][j] for x in range(3)) for j in range(3)] for i in range(3)]
        out.append((Qw, [sum(b[x] * P[x][i] for x in range(3)) for i in range(3)], c))
    return out


def upper_bound(Q, b, c, m, h):
    """An upper bound of w^T Q w + b . w + c over the cube |w - m|_inf <= h, exactly.

    With w = m + h u, u in [-1, 1]^3: g(m) + sum_i max(a_i u^2 + p_i u) + h^2 sum_{i != k} |Q_ik|,
    a_i = h^2 Q_ii, p_i = h (2 Q m + b)_i; the univariate maximum is a + |p| unless a < 0 and the
    vertex -p / (2 a) lies inside, then -p^2 / (4 a).
    """
    Qm = [sum(Q[i][k] * m[k] for k in range(3)) for i in range(3)]
    value = sum(m[i] * Qm[i] for i in range(3)) + sum(b[i] * m[i] for i in range(3)) + c
    h2 = h * h
    for i in range(3):
        a, p = h2 * Q[i][i], h * (2 * Qm[i] + b[i])
        value += -p * p / (4 * a) if a < 0 and abs(p) < -2 * a else a + abs(p)
        value += h2 * sum(abs(Q[i][k]) for k in range(3) if k != i)
    return value


def _cells(data, key, extra):
    cells = data.get(key)
    if not isinstance(cells, list):
        raise BadInput(f"{key}: expected a list")
    out = []
    for cell in cells:
        if not isinstance(cell, list) or len(cell) != 4 + extra or any(
                isinstance(x, bool) or not isinstance(x, int) for x in cell[:4 + min(extra, 2)]):
            raise BadInput(f"{key}: every cell is [level, i, j, k{', j1, j2, lambda' if extra else ''}]")
        lev, *ijk = cell[:4]
        if not 0 <= lev <= 62 or any(not 0 <= x < (1 << lev) for x in ijk):
            raise Invalid(f"{key}: cell {cell[:4]} is not a dyadic cube of the region")
        out.append(cell)
    return out


def _box(cell):
    lev, *ijk = cell[:4]
    h = F(1, 1 << lev)
    return [-1 + (2 * x + 1) * h for x in ijk], h


def _contains(cell, w):
    m, h = _box(cell)
    return all(abs(x - c) <= h for x, c in zip(w, m))


def _meets_line(cell, wc, d, beta):
    """Whether the line wc + t d, t in [beta[0], beta[1]] (None: unbounded), meets the closed cell."""
    m, h = _box(cell)
    lo, hi = beta
    for c, x, y in zip(m, wc, d):
        a, b = c - h - x, c + h - x
        if y == 0:
            if not a <= 0 <= b:
                return False
            continue
        t1, t2 = (a / y, b / y) if y > 0 else (b / y, a / y)
        lo = t1 if lo is None or t1 > lo else lo
        hi = t2 if hi is None or t2 < hi else hi
    return lo is None or hi is None or lo <= hi


def check(data) -> tuple[bool, str]:
    """Check a certificate (the parsed JSON object); returns (valid, one-line message).

    Raises BadInput when the object is not a certificate at all.
    """
    try:
        return True, _check(data)
    except Invalid as exc:
        return False, str(exc)


def _check(data) -> str:
    _binding(data)
    forms, C2U, J, a = _model(data)
    verdict = data["verdict"]
    P = _matrix(data.get("P"), "P", 3, 3)
    box, half = _num(data.get("box"), "box"), _num(data.get("half_width"), "half_width")
    q_goal = _vector(data.get("q_goal"), "q_goal", 3)
    kept, removed = _cells(data, "kept", 0), _cells(data, "removed", 3)
    rtol = F(RTOL)
    # 2. the region
    Pinv = _inverse3(P)
    if not box > 0 or not half > 0 or any(sum(abs(x) for x in row) * half > 1 for row in Pinv):
        raise Invalid("the cells do not cover the box |q_i| <= half_width")
    if half * half < box * box * sum(x * x for x in q_goal):
        raise Invalid("half_width is smaller than box * |q_goal|")
    w_goal = [_dot(row, q_goal) for row in Pinv]
    if any(abs(x) > 1 for x in w_goal):
        raise Invalid("the goal lies outside the region")
    if data.get("claim") != claim_text(verdict, float(half), float(box)):
        raise Invalid("the claim is not what the cells prove")
    # 3. the tiling
    if not kept and not removed:
        raise BadInput("no cells")
    if not kept:
        raise Invalid("no kept cell: rest lies in none")
    every = [tuple(c[:4]) for c in kept] + [tuple(c[:4]) for c in removed]
    seen = set(every)
    if len(seen) != len(every):
        raise Invalid("a cell is listed twice")
    for lev, i, j, k in every:
        for up in range(1, lev + 1):
            if (lev - up, i >> up, j >> up, k >> up) in seen:
                raise Invalid(f"cell {[lev, i, j, k]} lies inside cell {[lev - up, i >> up, j >> up, k >> up]}")
    top = max(c[0] for c in every)
    if sum(1 << 3 * (top - c[0]) for c in every) != 1 << 3 * top:
        raise Invalid("the cells do not tile the region (a cell is missing)")
    # 4. every removed cell is invalid on its closed box
    wforms = _in_w(forms, P)
    floor = -rtol * (1 + SCALE_TOL)
    combined = {}
    for cell in removed:
        c1, c2, lam = cell[4:]
        m, h = _box(cell)
        if c1 == -1:  # outside the box: sign (P w)_axis > half_width on the whole cell
            if verdict != "unreachable_within":
                raise Invalid(f"removed cell {cell[:4]}: 'outside the box' proves nothing for a global claim")
            if c2 not in (0, 1, 2) or isinstance(lam, bool) or lam not in (1, -1):
                raise BadInput("removed: an outside proof is [-1, axis, +-1]")
            row = P[c2]
            if not lam * _dot(row, m) - h * sum(abs(x) for x in row) > half:
                raise Invalid(f"removed cell {cell[:4]} is not outside the box")
            continue
        if not (isinstance(c1, int) and isinstance(c2, int)) or isinstance(c1, bool) or isinstance(c2, bool) \
                or not (0 <= c1 < 8 and 0 <= c2 < 8):
            raise Invalid(f"removed cell {cell[:4]}: constraint indices {c1}, {c2} (there are 8 constraints)")
        lam = _num(lam, "removed: lambda")
        if not 0 <= lam <= 1:
            raise Invalid(f"removed cell {cell[:4]}: lambda {lam} is not in [0, 1]")
        key = (c1, c2, lam)
        if key not in combined:
            (Qa, ba, ca), (Qb, bb, cb) = wforms[c1], wforms[c2]
            combined[key] = ([[lam * x + (1 - lam) * y for x, y in zip(ra, rb)] for ra, rb in zip(Qa, Qb)],
                             [lam * x + (1 - lam) * y for x, y in zip(ba, bb)], lam * ca + (1 - lam) * cb)
        if not upper_bound(*combined[key], m, h) < floor:
            raise Invalid(f"removed cell {cell[:4]} is not proven invalid (constraints {c1}, {c2})")
    # 5. the lift-off line: C2 U q + J = 0
    r1, r2 = C2U
    mq = _cross(r1, r2)
    m2 = _dot(mq, mq)
    if m2 == 0:
        raise Invalid("not certifiable: C2 is rank deficient, the lift-off states are no line")
    qc = [-(J[0] * x + J[1] * y) / m2 for x, y in zip(_cross(r2, mq), _cross(mq, r1))]
    wc, d = [_dot(row, qc) for row in Pinv], [_dot(row, mq) for row in Pinv]
    beta = (None, None)
    if verdict == "unreachable_within":  # the line's part inside |q_i| <= half
        lo = hi = None
        for c, x in zip(qc, mq):
            if x == 0:
                if abs(c) > half:
                    lo, hi = F(1), F(-1)
                continue
            t1, t2 = sorted(((-half - c) / x, (half - c) / x))
            lo, hi = (t1 if lo is None else max(lo, t1)), (t2 if hi is None else min(hi, t2))
        beta = (lo, hi)
    # 6. the start's group
    starts = [n for n, c in enumerate(kept) if _contains(c, [F(0)] * 3)]
    if not starts:
        raise Invalid("the start lies in no kept cell")
    group = _group(kept, starts)
    for n in sorted(group):
        cell = kept[n]
        if verdict == "unreachable" and (any(x == 0 or x == (1 << cell[0]) - 1 for x in cell[1:4])):
            raise Invalid(f"the start's group reaches the region's boundary (cell {cell[:4]})")
        if _meets_line(cell, wc, d, beta):
            raise Invalid(f"the start's group meets the lift-off line (cell {cell[:4]}): a valid lift-off state "
                          "may be reachable")
    if data["table"] == "nodes":
        _heights(data, kept, group, P)
    # the claim, from what was checked
    # |Psi|^2 = 2 a^2 q_0^2 + q_1^2 + q_2^2 >= min(1, 2 a^2) |q|^2: |Psi| <= R keeps |q| <= half (rounded down)
    R_mm = 1e3 * float(half) * min(1.0, float(2 * a * a)) ** 0.5 * (1 - 1e-9)
    n_kept, n_rem = len(kept), len(removed)
    where = ("however far the fingers move" if verdict == "unreachable" else
             f"while the fingers stay within {R_mm:.4g} mm of rest (|q| <= {float(half):.6g} m)")
    return (f"valid ({verdict}): no continuous path of valid states (every scaled constraint >= -{RTOL:g}) leads "
            f"from rest to a valid lift-off state {where}; linear model, {data['table']} table model, fingers "
            f"{data['placement']['fingers']} ({n_kept} kept and {n_rem} removed cells)")


def _heights(data, kept, group, P):
    """``nodes`` table model: every height row h0 + s . q >= 0 on every cell of the start's group."""
    rows = data.get("heights")
    nodes, sup = data["placement"]["nodes"], set(data["placement"]["supports"])
    if not isinstance(rows, list) or sorted(r[0] for r in rows if isinstance(r, list) and r) != \
            [k for k in range(nodes) if k not in sup]:
        raise Invalid("heights: the nodes table model needs one row per node that is no support")
    for r in rows:
        if len(r) != 5:
            raise BadInput("heights: rows are [node, h0, s0, s1, s2]")
        h0, s = _num(r[1], "heights"), [_num(x, "heights") for x in r[2:]]
        sw = [sum(s[x] * P[x][i] for x in range(3)) for i in range(3)]
        for n in group:
            m, h = _box(kept[n])
            if h0 + _dot(sw, m) - h * sum(abs(x) for x in sw) < 0:
                raise Invalid(f"heights: node {r[0]} may reach below the table on the start's group")


def _group(kept, starts):
    """Indices of the kept cells joined to ``starts`` by chains of touching cells.

    Cells are integer intervals at the finest level; two closed cells touch when their extents
    overlap or meet on every axis. Sorted by their lower x, a cell can only touch cells whose
    lower x is at most its upper x (a sweep over x; each pair is tested once).
    """
    top = max(c[0] for c in kept)
    ext = []
    for lev, *ijk in kept:
        s = top - lev
        ext.append([(x << s, (x + 1) << s) for x in ijk])
    order = sorted(range(len(kept)), key=lambda n: ext[n][0][0])
    neighbours = [[] for _ in kept]
    for a, n in enumerate(order):
        en = ext[n]
        for m in order[a + 1:]:
            em = ext[m]
            if em[0][0] > en[0][1]:
                break
            if all(em[d][0] <= en[d][1] and en[d][0] <= em[d][1] for d in range(3)):
                neighbours[n].append(m)
                neighbours[m].append(n)
    reach, todo = set(starts), list(starts)
    while todo:
        for m in neighbours[todo.pop()]:
            if m not in reach:
                reach.add(m)
                todo.append(m)
    return reach


def check_file(path) -> tuple[int, str]:
    """Check a certificate file: (0, message) valid, (1, message) invalid, (2, message) bad input."""
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        return 2, f"{path}: cannot read a certificate: {exc.__class__.__name__}: {exc}".splitlines()[0]
    try:
        ok, msg = check(data)
    except (BadInput, KeyError, TypeError, AttributeError) as exc:
        return 2, f"{path}: not a certificate: {exc}"
    return (0 if ok else 1), f"{path}: {msg}"


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python -m fingerlift.certcheck CERTIFICATE.json", file=sys.stderr)
        sys.exit(2)
    rc, message = check_file(sys.argv[1])
    print(message)
    sys.exit(rc)
