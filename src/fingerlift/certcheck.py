"""An independent checker of unreachability certificates, in rigorous ball and exact arithmetic.

It shares no code with the search that wrote the certificate (the standard library and
python-flint's arb balls only) and reads every float in the file as the exact rational it
denotes. It does not take the certificate's word for the model: it derives the ring's stiffness,
gravity, rest state and reduced model from the embedded scenario and nodes in arb balls
(:func:`derive`), proves the file's model encloses it, and builds the constraints (eqs. 4, 15,
16, 19 of the paper: finger forces f = C1 Psi, normals a = n + L Psi, support forces C2 Psi + J)
with the scenario's friction; then it checks, in this order (docs/certificates.md walks through
each step):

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
import math
import sys
from fractions import Fraction as F

FORMAT = "fingerlift-certificate/2"
RTOL = 1e-9  # the documented tolerance of every scaled constraint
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


# -- the model, derived from the scenario (python-flint's arb balls) ----------------------------
GRAVITY = 9.81  # m/s^2, along -y (the value fingerlift's model uses)
PREC = 128  # bits of the balls (at 96 an ill-conditioned rest solve, fingers two nodes apart, left J only 4e-8
# tight, wider than MODEL_RTOL: tests/test_certcheck_derivation.py)


def derive(scenario: dict, nodes, fingers, supports):
    """The reduced model of a ring placement, derived from the scenario alone, in arb balls.

    The ring (Section II): strain energy (E w h / 2) integral (eps^2 + h^2/12 zeta^2) ds, the
    elongation constant per segment (K_e = (E w h / l_e) b b^T, b = (-t_e, t_e)) and the change
    of turning angle lumped at each node over s_i = (l_{i-1} + l_i) / 2 (K_i = (E w h^3 / 12 / s_i)
    b b^T, b = (n_1 / l_1, -n_2 / l_2 - n_1 / l_1, n_2 / l_2) on nodes i-1, i, i+1, n the
    segments' left normals); gravity rho g w h times half of each adjacent segment. The rest
    state u pins both supports' y and the first support's x (eq. 1); J are the pins' y
    reactions. Condensing K onto the contact dofs c = (f1x, f1y, f2x, f2y, s1y, s2y) gives
    C = K_cc - K_co K_oo^-1 K_oc (eq. 4), whose blocks are C1 (fingers) and C2 (supports), and
    the response S = du/dPsi with the supports held; the normals at the fingers are
    n_i = ROT90 (x_{i+1} - x_{i-1}) at rest and turn by L = ROT90 (S_{i+1} - S_{i-1}) (eq. 15).

    Returns a dict of balls: C1 (4 x 4), C2 (2 x 4), J (2), n (2 x 2), L (4 x 4), weight.
    """
    from flint import arb, arb_mat, ctx

    ctx.prec = PREC
    obj, mat = scenario["object"], scenario["material"]
    E, rho = arb(mat["young"]), arb(mat["density"])
    h, w = arb(obj["wall"]), arb(obj["depth"])
    X = [(arb(x), arb(y)) for x, y in nodes]
    n = len(X)
    d = [(X[(i + 1) % n][0] - X[i][0], X[(i + 1) % n][1] - X[i][1]) for i in range(n)]
    ln = [(dx * dx + dy * dy).sqrt() for dx, dy in d]
    t = [(dx / l, dy / l) for (dx, dy), l in zip(d, ln)]
    nrm = [(-ty, tx) for tx, ty in t]  # ROT90 t: inward for a counter-clockwise ring
    EA, EI = E * w * h, E * w * h * h * h / 12
    K = [{} for _ in range(2 * n)]  # sparse rows: dof -> {dof: ball}

    def add(dofs, b, k):
        for a, ba in zip(dofs, b):
            row = K[a]
            for c, bc in zip(dofs, b):
                row[c] = row.get(c, 0) + k * ba * bc

    for i in range(n):
        j = (i + 1) % n
        add([2 * i, 2 * i + 1, 2 * j, 2 * j + 1], [-t[i][0], -t[i][1], t[i][0], t[i][1]], EA / ln[i])
        p = (i - 1) % n
        l1, n1, l2, n2 = ln[p], nrm[p], ln[i], nrm[i]
        b = [n1[0] / l1, n1[1] / l1, -n2[0] / l2 - n1[0] / l1, -n2[1] / l2 - n1[1] / l1, n2[0] / l2, n2[1] / l2]
        add([2 * p, 2 * p + 1, 2 * i, 2 * i + 1, 2 * j, 2 * j + 1], b, EI / ((l1 + l2) / 2))
    G = [arb(0)] * (2 * n)
    for i in range(n):
        G[2 * i + 1] = -rho * arb(GRAVITY) * w * h * (ln[i] + ln[(i - 1) % n]) / 2
    weight = -sum(G[1::2], arb(0))

    def solve(free, rhs_cols):  # K_oo^-1 rhs, rigorously, in the ring's band (:func:`spd_band_solve`)
        return spd_band_solve(K, free, rhs_cols, n)

    s1, s2 = supports
    f1, f2 = fingers
    # condensation onto the contact dofs (eq. 4), gravity condensed with it: one solve
    c = [2 * f1, 2 * f1 + 1, 2 * f2, 2 * f2 + 1, 2 * s1 + 1, 2 * s2 + 1]
    o = [a for a in range(2 * n) if a not in set(c)]
    Y = solve(o, [[K[a].get(cc, 0) for a in range(2 * n)] for cc in c] + [G])  # K_oo^-1 (K_oc, G_o)
    at = {oo: r for r, oo in enumerate(o)}
    C = [[K[a].get(b, arb(0)) - sum((v * Y[at[oo]][k] for oo, v in K[a].items() if oo in at), arb(0))
          for k, b in enumerate(c)] for a in c]
    Gc = [G[a] - sum((v * Y[at[oo]][6] for oo, v in K[a].items() if oo in at), arb(0)) for a in c]
    # the rest state (eq. 1): supports' y at 0; the fingers carry nothing, C1 u_f = G_f condensed.
    # C1 is singular (translating the ring along x), so f1x is held at 0: another gauge of x than
    # fingerlift's, which moves the ring rigidly and changes neither the normals nor J.
    uf = [arb(0)] + list(_solve3([[C[r][k] for k in (1, 2, 3)] for r in (1, 2, 3)], [Gc[r] for r in (1, 2, 3)]))
    u = [arb(0)] * (2 * n)
    for k in range(4):
        u[c[k]] = uf[k]
    for r, oo in enumerate(o):
        u[oo] = Y[r][6] - sum((Y[r][k] * uf[k] for k in range(4)), arb(0))
    J = [sum((v * u[cc] for cc, v in K[a].items()), arb(0)) - G[a] for a in (2 * s1 + 1, 2 * s2 + 1)]
    S = [[arb(0)] * 4 for _ in range(2 * n)]
    for k in range(4):
        S[c[k]][k] = arb(1)
        for r, oo in enumerate(o):
            S[oo][k] = -Y[r][k]
    rot = lambda v: (-v[1], v[0])  # noqa: E731
    normals, L = [], []
    for f in (f1, f2):
        a, b = (f + 1) % n, (f - 1) % n
        normals.append(list(rot((X[a][0] + u[2 * a] - X[b][0] - u[2 * b], X[a][1] + u[2 * a + 1] - X[b][1] - u[2 * b + 1]))))
        dx = [S[2 * a][k] - S[2 * b][k] for k in range(4)]
        dy = [S[2 * a + 1][k] - S[2 * b + 1][k] for k in range(4)]
        L += [[-x for x in dy], dx]  # ROT90 (dx, dy) = (-dy, dx)
    return {"C1": [row[:4] for row in C[:4]], "C2": [row[:4] for row in C[4:]], "J": J, "n": normals, "L": L,
            "weight": weight}


def spd_band_solve(K, free, rhs_cols, n):
    """X = A^-1 B, rigorously, for A the rows and columns ``free`` of the ring's stiffness K
    (sparse rows of balls) and B the columns ``rhs_cols`` (each indexed by dof).

    The ring's nodes are taken in the folded order 0, n-1, 1, n-2, ...: a node couples only to
    its neighbours and theirs (bending spans three nodes), so in this order the closed ring's
    matrix is banded (about ten dofs wide, the ring's corner coupling included) and each step
    below costs O(N bw) or O(N bw^2) ball operations instead of a dense solve's O(N^3). A ball
    LDL^T would be rigorous too, but its radii grow geometrically along the band (the wrapping
    effect: by row 190 of 234 a pivot's ball holds 0), so the factorizations are approximate and
    only the bound is rigorous:

    1. approximate LDL^T factors of mid(A) and of mid(A) - sigma I (point values at 128 bits;
       no approximation decides anything);
    2. lambda_min(A) >= sigma - ||E||_inf, E = A - sigma I - L D L^T enclosed in balls: with
       every (exact, point) pivot of D > 0, L D L^T is positive semi-definite (x^T L D L^T x =
       sum_i D_i ((L^T x)_i)^2), A and E are symmetric, and ||E||_2 <= ||E||_inf for a
       symmetric E; sigma is half an estimate of lambda_min (the Rayleigh quotient after three
       steps of inverse iteration), halved again until this bound is positive;
    3. per column, x~ from the approximate factors of mid(A) and the residual r = b - A x~ in
       balls; then |x - x~|_2 = |A^-1 r|_2 <= |r|_2 / lambda_min, the radius given to every
       entry of x~ (at 120 nodes the widest, J's, is 1e-20 of its largest entry; the dense ball
       solve's was 1e-23).

    The exact K is symmetric (each ball of ``K[a][c]`` and ``K[c][a]`` encloses the same real number),
    so E's bound reads A's lower triangle. Returns rows in the order of ``free``.
    """
    from flint import arb

    fold = {}
    for p in range(n):
        fold[p // 2 if p % 2 == 0 else n - 1 - p // 2] = p
    order = sorted(free, key=lambda a: (fold[a // 2], a % 2))
    at = {d: r for r, d in enumerate(order)}
    N = len(order)
    full = [{at[c]: v for c, v in K[a].items() if c in at} for a in order]
    lower = [{c: v for c, v in row.items() if c <= r} for r, row in enumerate(full)]
    bw = max(r - min(row) for r, row in enumerate(lower))
    mid = [{c: v.mid() for c, v in row.items()} for row in lower]

    def factor(shift):  # approximate L (strictly lower, unit diagonal) and D of mid(A) - shift I
        L, D = [{} for _ in range(N)], [None] * N
        for i in range(N):
            LDi, Ai = {}, mid[i]
            for j in range(max(0, i - bw), i):
                s = Ai.get(j, 0)
                Lj = L[j]
                for k, v in LDi.items():
                    if k in Lj:
                        s = s - v * Lj[k]
                if s != 0:
                    LDi[j] = arb(s).mid()
            d = Ai.get(i, 0) - shift
            for j, v in LDi.items():
                L[i][j] = (v / D[j]).mid()
                d = d - L[i][j] * v
            D[i] = arb(d).mid()
            if not D[i] > 0:
                return None
        return L, D

    def solve(L, D, y):  # (L D L^T)^-1 y, approximately (points)
        y = list(y)
        for i in range(N):
            for j, v in L[i].items():
                y[i] = y[i] - v * y[j]
        for i in range(N - 1, -1, -1):
            z = y[i] / D[i]
            for k, v in LT[i]:
                z = z - v * y[k]
            y[i] = z.mid()
        return y

    def residual(b, x):  # b - A x, in balls
        return [b[i] - sum((v * x[c] for c, v in full[i].items()), arb(0)) for i in range(N)]

    fac = factor(0)
    if fac is None:
        raise Invalid("the ring's stiffness is not positive definite with the fingers and supports held")
    L, D = fac
    LT = [[] for _ in range(N)]
    for i in range(N):
        for j, v in L[i].items():
            LT[j].append((i, v))
    v = [arb(1)] * N  # inverse iteration, then v's Rayleigh quotient: an estimate of lambda_min from above
    for _ in range(3):
        w = solve(L, D, v)
        norm = sum((x * x for x in w), arb(0)).sqrt()
        v = [(x / norm).mid() for x in w]
    sigma = (sum((v[i] * sum((a.mid() * v[c] for c, a in full[i].items()), arb(0)) for i in range(N)), arb(0))
             .mid() / 2)
    for _ in range(40):
        fs = factor(sigma)
        if fs is not None:
            Ls, Ds = fs
            rowsum = [arb(0)] * N
            for i in range(N):
                for j in range(max(0, i - bw), i + 1):
                    e = lower[i].get(j, arb(0)) - (sigma if i == j else 0) - (Ds[j] if i == j else 0) \
                        - (Ds[j] * Ls[i][j] if j in Ls[i] else 0)
                    Li, Lj = Ls[i], Ls[j]
                    for k in range(max(0, i - bw), j):
                        if k in Li and k in Lj:
                            e = e - Li[k] * Ds[k] * Lj[k]
                    rowsum[i] += abs(e)
                    if j != i:
                        rowsum[j] += abs(e)
            eta = max((x.upper() for x in rowsum), default=arb(0))  # >= ||E||_inf, E = A - sigma I - Ls Ds Ls^T
            lam = sigma - eta
            if lam > 0:
                break
        sigma = sigma / 2
    else:
        raise Invalid("the ring's stiffness is not positive definite with the fingers and supports held")
    cols = []
    for col in rhs_cols:
        b = [arb(col[a]) for a in order]
        x = solve(L, D, [y.mid() for y in b])
        r = residual(b, x)
        r2 = sum((abs(y).upper() ** 2 for y in r), arb(0)).upper()  # >= |r|_2^2
        rad = (r2.sqrt().upper() / lam.lower()).upper()
        cols.append([p + arb(0, rad) for p in x])
    return [[cols[k][at[a]] for k in range(len(rhs_cols))] for a in free]


def _solve3(A, y):
    """x with A x = y, 3 x 3, by Cramer's rule (balls)."""
    det = lambda M: (M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1])  # noqa: E731
                     - M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0])
                     + M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]))
    D = det(A)
    if D.contains(0):
        raise Invalid("the fingers cannot hold the ring at rest (a singular reduced stiffness)")
    return [det([[y[r] if k == col else A[r][k] for k in range(3)] for r in range(3)]) / D for col in range(3)]


def _rational(x):
    """The exact rational value of an arb's midpoint, and an upper bound of its radius."""
    mm, me = x.mid().man_exp()
    rm, re = x.rad().man_exp()
    mid = F(int(mm)) * (F(2) ** int(me))
    rad = F(int(rm)) * (F(2) ** int(re))
    return mid, rad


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
    """The eight constraints g_j(q) = q^T Q_j q + b_j . q + c_j in planning coordinates, as balls
    derived from the scenario (:func:`derive`), and the support rows C2 U, J."""
    from flint import arb

    sc, pl = data["scenario"], data["placement"]
    nodes = data.get("nodes")
    if not isinstance(nodes, list) or len(nodes) != pl["nodes"]:
        raise Invalid("nodes: one (x, y) per ring node expected")
    nodes = _matrix(nodes, "nodes", len(nodes), 2)
    _geometry(sc, nodes, pl)
    U = _matrix(data.get("U"), "U", 4, 3)
    a = U[0][0]
    if not (a > 0 and U == [[a, 0, 0], [0, 1, 0], [-a, 0, 0], [0, 0, 1]]):
        raise Invalid("U does not span the complement of the fingers' common x translation")
    mdl = derive(sc, [[float(x), float(y)] for x, y in nodes], pl["fingers"], pl["supports"])
    _agrees(data["model"], mdl)
    k = arb(sc["grasp"]["mu"]) * arb(sc["grasp"]["kappa"])
    W = mdl["weight"]
    Ua = [[arb(x.numerator) / arb(x.denominator) for x in row] for row in U]  # exact: binary64 values
    CU = [[sum((mdl["C1"][r][c] * Ua[c][i] for c in range(4)), arb(0)) for i in range(3)] for r in range(4)]
    LU = [[sum((mdl["L"][r][c] * Ua[c][i] for c in range(4)), arb(0)) for i in range(3)] for r in range(4)]
    forms = []
    for i in range(2):
        fx, fy, lx, ly = CU[2 * i], CU[2 * i + 1], LU[2 * i], LU[2 * i + 1]
        nx, ny = mdl["n"][i]

        def prod(f, l, nb):  # f . q times (nb + l . q): quadratic part f l^T (symmetrized), linear nb f
            return [[(f[r] * l[c] + f[c] * l[r]) / 2 for c in range(3)] for r in range(3)], [nb * x for x in f]

        xx, yy, xy, yx = prod(fx, lx, nx), prod(fy, ly, ny), prod(fx, ly, ny), prod(fy, lx, nx)
        dot, crs = _add([(1, xx), (1, yy)]), _add([(1, xy), (-1, yx)])
        s = 1 / ((nx * nx + ny * ny).sqrt() * W)  # the cone constraints over |n_i| W
        for combo in (_add([(k * s, dot), (-s, crs)]), _add([(k * s, dot), (s, crs)]), _add([(s, dot)])):
            forms.append((combo[0], combo[1], arb(0)))
    C2U = [[sum((mdl["C2"][r][c] * Ua[c][i] for c in range(4)), arb(0)) for i in range(3)] for r in range(2)]
    for r in range(2):
        forms.append(([[arb(0)] * 3 for _ in range(3)], [x / W for x in C2U[r]], mdl["J"][r] / W))
    J = mdl["J"]
    if not all(j > 0 for j in J):
        raise Invalid("the start is not valid: a support force at rest is not positive")
    return forms, C2U, J, a


def constraint_forms(data) -> list:
    """The eight constraints the checker proves with, derived from a certificate's ``scenario``,
    ``placement``, ``nodes`` and ``U`` (steps 1 to 3 of docs/certificates.md; the file's ``model``
    must agree with the derivation, :data:`MODEL_RTOL`).

    Returns
    -------
    list of (Q, b, c)
        Per constraint g_j(q) = q^T Q q + b . q + c in planning coordinates q (m), as arb balls:
        Q 3 x 3 (1/m^2), b 3 (1/m), c (dimensionless); the order of fingerlift's
        ``HollowCSpace.constraints`` (per finger the two narrowed-cone edges and a.f, over
        |n_i| W; then both support forces over W).

    Raises
    ------
    Invalid
        The nodes or the model do not fit the scenario, or the start is not valid.
    """
    return _model(data)[0]


#: How far (relative to each family's largest entry) the certificate's model may be from the derived one.
MODEL_RTOL = 1e-8


def _agrees(model, derived):
    """The certificate's model numbers (the certifier's floats) agree with the derivation."""
    if not isinstance(model, dict):
        raise BadInput("model: expected an object")
    for key in ("C1", "C2", "J", "n", "L", "weight"):
        ref = derived[key]
        flat = lambda v: [y for x in v for y in flat(x)] if isinstance(v, list) else [v]  # noqa: E731
        mine, theirs = [float(_rational(x)[0]) for x in flat(ref)], flat(model.get(key))
        if len(theirs) != len(mine) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in theirs):
            raise BadInput(f"model.{key}: expected {len(mine)} numbers")
        top = max(abs(x) for x in mine) or 1.0
        if max(abs(x - y) for x, y in zip(mine, theirs)) > MODEL_RTOL * top:
            raise Invalid(f"model.{key} is not the scenario's (derived from the ring, its material and the placement)")


def _geometry(sc, nodes, pl):
    """The nodes are the scenario's ring as placed: each finger point's nearest node is the
    placement's finger, and the ring rests on the two supports (both at the lowest height)."""
    size = max(max(x for x, _ in nodes) - min(x for x, _ in nodes), max(y for _, y in nodes) - min(y for _, y in nodes))
    for k, (point, f) in enumerate(zip(sc["grasp"]["fingers"], pl["fingers"])):
        px, py = (_num(v, "scenario grasp.fingers") for v in point)
        dist = [(x - px) ** 2 + (y - py) ** 2 for x, y in nodes]
        if dist[f] != min(dist):
            raise Invalid(f"placement: finger {k + 1} is not the node nearest the scenario's finger point")
    s1, s2 = pl["supports"]
    low = min(nodes[s1][1], nodes[s2][1])
    tol = size * F(1, 10**9)
    if abs(nodes[s1][1] - nodes[s2][1]) > tol or any(y < low - tol for _, y in nodes):
        raise Invalid("placement: the ring does not rest on its two supports (a node lies lower)")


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


def _ball(x):
    from flint import arb

    return arb(x.numerator) / arb(x.denominator)


def _enclose(forms):
    """Balls to rationals: per form its midpoints (Q, b, c) and eps >= |g - g_mid| on |w_i| <= 1."""
    out = []
    for Q, b, c in forms:
        Qr = [[_rational(x) for x in row] for row in Q]
        br, cr = [_rational(x) for x in b], _rational(c)
        eps = sum(r for row in Qr for _, r in row) + sum(r for _, r in br) + cr[1]
        out.append(([[m for m, _ in row] for row in Qr], [m for m, _ in br], cr[0], eps))
    return out


class IntForm:
    """A quadratic form w^T Q w + b . w + c (rationals, eps >= its error on |w_i| <= 1) held as
    integers N 2^E (about 62 bits; the rounding, at most 13 halves of 2^E, joins eps), and the
    test ``below``: its exact upper bound on a dyadic cell (:func:`upper_bound`) plus eps is
    < ``limit``, in integer arithmetic.

    For the cell of level L at integer position (i, j, k): w = M / 2^L with M_a = 2 i_a + 1 - 2^L
    and h = 2^-L. Times 4^L / 2^E the bound is the integer-valued
    sum_i M_i (Q M)_i + 2^L b . M + 4^L c + sum_i max_i + sum_{i != k} |Q_ik|, where max_i is
    A + |P| with A = Q_ii, P = 2 (Q M)_i + 2^L b_i, unless A < 0 and |P| < -2 A: then
    P^2 / (-4 A), rounded up.
    """

    def __init__(self, Q, b, c, eps, limit):
        Q = [[(Q[i][k] + Q[k][i]) / 2 for k in range(3)] for i in range(3)]  # the same form, symmetric
        vals = [x for row in Q for x in row] + list(b) + [c, eps]
        denom = math.lcm(*(x.denominator for x in vals))
        self._setup([x.numerator * (denom // x.denominator) for x in vals], denom, limit)

    @classmethod
    def of_integers(cls, V, denom, limit):
        """The form whose Q (symmetric, row by row), b, c and eps are the integers V (13 + 1) over
        ``denom`` (> 0): what __init__ makes of the same rationals, without rational arithmetic."""
        form = cls.__new__(cls)
        form._setup(V, denom, limit)
        return form

    def _setup(self, V, denom, limit):
        top = max(abs(x) for x in V[:13])
        e = (top.bit_length() - denom.bit_length() - 62) if top else 0
        num, den = (1, denom << e) if e >= 0 else (1 << -e, denom)  # x / 2^E = x num / den
        rnd = [(2 * x * num + den) // (2 * den) for x in V[:13]]  # nearest integer to x / 2^E
        self.Q = [rnd[0:3], rnd[3:6], rnd[6:9]]
        self.b, self.c = rnd[9:12], rnd[12]
        self.off = sum(abs(self.Q[i][k]) for i in range(3) for k in range(3) if i != k)
        unit = F(2) ** e
        t = (limit - F(V[13], denom) - 13 * unit / 2) / unit  # the threshold in units of 2^E
        self.tn, self.td = t.numerator, t.denominator

    def below(self, level, ijk) -> bool:
        (q00, q01, q02), (q10, q11, q12), (q20, q21, q22) = self.Q
        b0, b1, b2 = self.b
        s = 1 << level
        i, j, k = ijk
        m0, m1, m2 = 2 * i + 1 - s, 2 * j + 1 - s, 2 * k + 1 - s
        p0, p1, p2 = q00 * m0 + q01 * m1 + q02 * m2, q10 * m0 + q11 * m1 + q12 * m2, q20 * m0 + q21 * m1 + q22 * m2
        value = m0 * p0 + m1 * p1 + m2 * p2 + s * (b0 * m0 + b1 * m1 + b2 * m2) + s * s * self.c + self.off
        for A, P in ((q00, 2 * p0 + s * b0), (q11, 2 * p1 + s * b1), (q22, 2 * p2 + s * b2)):
            if A < 0 and abs(P) < -2 * A:
                value -= (P * P) // (4 * A)  # + ceil(P^2 / (-4 A))
            else:
                value += A + abs(P)
        return value * self.td < self.tn * s * s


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
    size, ints = 4 + extra, 4 + min(extra, 2)
    for cell in cells:
        if not isinstance(cell, list) or len(cell) != size or not all(type(x) is int for x in cell[:ints]):
            raise BadInput(f"{key}: every cell is [level, i, j, k{', j1, j2, lambda' if extra else ''}]")
        lev, i, j, k = cell[:4]
        if not 0 <= lev <= 62 or not (0 <= i < (1 << lev) and 0 <= j < (1 << lev) and 0 <= k < (1 << lev)):
            raise Invalid(f"{key}: cell {cell[:4]} is not a dyadic cube of the region")
    return list(cells)


def _box(cell):
    lev, *ijk = cell[:4]
    h = F(1, 1 << lev)
    return [-1 + (2 * x + 1) * h for x in ijk], h


def _contains(cell, w):
    m, h = _box(cell)
    return all(abs(x - c) <= h for x, c in zip(w, m))


def _meets_line(cell, wc, d, beta, widen=0):
    """Whether the line wc + t d, t in [beta[0], beta[1]] (None: unbounded), meets the closed cell
    widened by ``widen``."""
    m, h = _box(cell)
    h = h + widen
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
    wforms = _enclose(_in_w(forms, [[_ball(x) for x in row] for row in P]))
    # each form's symmetrized Q, b, c, eps as integers over one common denominator (exact)
    rows = [[(Q[i][k] + Q[k][i]) / 2 for i in range(3) for k in range(3)] + list(b) + [c, e] for Q, b, c, e in wforms]
    denom = math.lcm(*(x.denominator for row in rows for x in row))
    wints = [[x.numerator * (denom // x.denominator) for x in row] for row in rows]
    combined = {}
    for cell in removed:
        c1, c2, lam = cell[4:]
        if c1 == -1:  # outside the box: sign (P w)_axis > half_width on the whole cell
            m, h = _box(cell)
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
        key = (c1, c2, lam) if type(lam) in (int, float) else None  # a value seen before is checked already
        if key not in combined:  # lambda g_c1 + (1 - lambda) g_c2, exactly: integers over denom * lambda's denominator
            lam = _num(lam, "removed: lambda")
            if not 0 <= lam <= 1:
                raise Invalid(f"removed cell {cell[:4]}: lambda {lam} is not in [0, 1]")
            p, dl = lam.numerator, lam.denominator
            combined[key] = IntForm.of_integers([p * x + (dl - p) * y for x, y in zip(wints[c1], wints[c2])],
                                                denom * dl, -rtol)
        if not combined[key].below(cell[0], cell[1:4]):
            raise Invalid(f"removed cell {cell[:4]} is not proven invalid (constraints {c1}, {c2})")
    # 5. the lift-off line: C2 U q + J = 0, the midpoints' line and how far the true one can be
    (r1, r2), (J1, J2) = ([[_rational(x)[0] for x in row] for row in C2U], [_rational(j)[0] for j in J])
    mq = _cross(r1, r2)
    m2 = _dot(mq, mq)
    if m2 == 0:
        raise Invalid("not certifiable: C2 is rank deficient, the lift-off states are no line")
    qc = [-(J1 * x + J2 * y) / m2 for x, y in zip(_cross(r2, mq), _cross(mq, r1))]
    reach = max(sum(abs(x) for x in row) for row in P)  # |q_i| <= reach on the region
    delta = [sum(_rational(x)[1] for x in row) * reach + _rational(j)[1] for row, j in zip(C2U, J)]
    shift = (delta[0] * max(abs(x) for x in _cross(r2, mq)) + delta[1] * max(abs(x) for x in _cross(mq, r1))) / m2
    widen = shift * max(sum(abs(x) for x in row) for row in Pinv)  # in w
    wc, d = [_dot(row, qc) for row in Pinv], [_dot(row, mq) for row in Pinv]
    beta = (None, None)
    if verdict == "unreachable_within":  # the line's part inside |q_i| <= half (widened by the shift)
        lo = hi = None
        for c, x in zip(qc, mq):
            if x == 0:
                if abs(c) > half + shift:
                    lo, hi = F(1), F(-1)
                continue
            t1, t2 = sorted(((-half - shift - c) / x, (half + shift - c) / x))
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
        if _meets_line(cell, wc, d, beta, widen):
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
