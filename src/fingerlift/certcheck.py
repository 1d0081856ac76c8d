"""An independent checker of unreachability certificates, in exact rational arithmetic.

It shares no code with the search that wrote the certificate (only the standard library:
``json``, ``fractions``) and trusts nothing in the file but its numbers. Every float in the file
is a binary64 value and is read as the exact rational it denotes. With Psi = U q, q = P w and the
constraints g_j(Psi) = Psi^T Q_j Psi + b_j . Psi + c_j, it checks:

1. the box: every q with |q_i| <= half_width has |(P^-1 q)_i| <= 1 (so the cells, which tile
   w in [-1, 1]^3, cover it), and half_width^2 >= box^2 |q_goal|^2;
2. the tiling: the kept and removed cells are dyadic cubes of [-1, 1]^3, none inside another,
   whose volumes add up to the whole: they tile the cube exactly;
3. every removed cell is invalid on its whole closed box: an upper bound of
   lambda g_j + (1 - lambda) g_k over the box, computed exactly, is < -rtol (then no point of it
   satisfies both g_j >= -rtol and g_k >= -rtol); or the cell lies outside the box: on all of
   it, sign (P w)_i > half_width (proof [-1, i, sign]);
4. the start w = 0 and the goal w = P^-1 q_goal each lie in some kept cell, and no chain of kept
   cells touching at faces, edges or corners joins a cell containing the start to one containing
   the goal.

Then no continuous path of valid states from q = 0 to q_goal stays inside the box: its points
lie in kept cells (1-3), and the kept cells of the start's group and those of the goal's are
disjoint closed sets (4).

:func:`check_file` returns (ok, message); ``python -m fingerlift.certcheck FILE`` exits 0 when the
certificate is valid, 1 when it is not, 2 when the file cannot be read as a certificate.
"""

from __future__ import annotations

import json
import sys
from fractions import Fraction as F


class BadInput(ValueError):
    """The file is not a readable certificate."""


def _num(x, what):
    if isinstance(x, bool) or not isinstance(x, (int, float)) or x != x or x in (float("inf"), float("-inf")):
        raise BadInput(f"{what}: not a finite number")
    return F(x)


def _matrix(data, key, rows, cols):
    m = data.get(key)
    if not isinstance(m, list) or len(m) != rows or any(not isinstance(r, list) or len(r) != cols for r in m):
        raise BadInput(f"{key}: expected a {rows} x {cols} array")
    return [[_num(x, key) for x in r] for r in m]


def _inverse3(A):
    """Exact inverse of a 3 x 3 rational matrix (adjugate over the determinant)."""
    det = (A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0])
           + A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]))
    if det == 0:
        raise BadInput("P: singular")
    cof = [[(A[(i + 1) % 3][(j + 1) % 3] * A[(i + 2) % 3][(j + 2) % 3]
             - A[(i + 1) % 3][(j + 2) % 3] * A[(i + 2) % 3][(j + 1) % 3]) for j in range(3)] for i in range(3)]
    return [[cof[j][i] / det for j in range(3)] for i in range(3)]


def _forms(data):
    """The constraints in w: (Qw, bw, c), Qw = T^T Q T, bw = T^T b with T = U P, exactly."""
    U, P = _matrix(data, "U", 4, 3), _matrix(data, "P", 3, 3)
    T = [[sum(U[a][m] * P[m][i] for m in range(3)) for i in range(3)] for a in range(4)]
    Qs, bs, cs = data.get("Q"), data.get("b"), data.get("c")
    if not (isinstance(Qs, list) and isinstance(bs, list) and isinstance(cs, list)) or not len(Qs) == len(bs) == len(cs) > 0:
        raise BadInput("Q, b, c: expected lists of the same length")
    forms = []
    for j, (Qj, bj, cj) in enumerate(zip(Qs, bs, cs)):
        Q = _matrix({"Q": Qj}, "Q", 4, 4)
        b = _matrix({"b": [bj]}, "b", 1, 4)[0]
        QT = [[sum(Q[a][c] * T[c][k] for c in range(4)) for k in range(3)] for a in range(4)]
        Qw = [[sum(T[a][i] * QT[a][k] for a in range(4)) for k in range(3)] for i in range(3)]
        Qw = [[(Qw[i][k] + Qw[k][i]) / 2 for k in range(3)] for i in range(3)]  # same form, symmetric
        bw = [sum(b[a] * T[a][i] for a in range(4)) for i in range(3)]
        forms.append((Qw, bw, _num(cj, "c")))
    return P, forms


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
            return out, f"{key}: cell {cell[:4]} is not a dyadic cube of the box"
        out.append(cell)
    return out, None


def _contains(cell, w):
    lev, *ijk = cell
    n = F(2, 1 << lev)  # the edge length
    return all(-1 + i * n <= x <= -1 + (i + 1) * n for i, x in zip(ijk, w))


def check(data) -> tuple[bool, str]:
    """Check a certificate (the parsed JSON object); returns (valid, one-line message).

    Raises BadInput when the object is not a certificate at all.
    """
    if not isinstance(data, dict) or data.get("format") != "fingerlift-certificate/1":
        raise BadInput("not a fingerlift certificate (format)")
    P, forms = _forms(data)
    rtol, box, half = (_num(data.get(k), k) for k in ("rtol", "box", "half_width"))
    q_goal = _matrix({"q_goal": [data.get("q_goal")]}, "q_goal", 1, 3)[0]
    kept, err = _cells(data, "kept", 0)
    removed, err2 = _cells(data, "removed", 3)
    if err or err2:
        return False, err or err2
    # 1. the box
    Pinv = _inverse3(P)
    if any(sum(abs(x) for x in row) * half > 1 for row in Pinv):
        return False, "the cells do not cover the box |q_i| <= half_width"
    if half < 0 or half * half < box * box * sum(x * x for x in q_goal):
        return False, "half_width is smaller than box * |q_goal|"
    # 2. the tiling
    every = [tuple(c[:4]) for c in kept] + [tuple(c[:4]) for c in removed]
    seen = set(every)
    if len(seen) != len(every):
        return False, "a cell is listed twice"
    for lev, i, j, k in every:
        for up in range(1, lev + 1):
            if (lev - up, i >> up, j >> up, k >> up) in seen:
                return False, f"cell {[lev, i, j, k]} lies inside cell {[lev - up, i >> up, j >> up, k >> up]}"
    top = max(c[0] for c in every)
    if sum(1 << 3 * (top - c[0]) for c in every) != 1 << 3 * top:
        return False, "the cells do not tile the box (a cell is missing)"
    # 3. every removed cell is invalid on its closed box
    combined = {}
    for cell in removed:
        lev, i, j, k, c1, c2, lam = cell
        h = F(1, 1 << lev)
        m = [-1 + (2 * x + 1) * h for x in (i, j, k)]
        if c1 == -1:  # outside the box: sign (P w)_axis > half_width on the whole cell
            if c2 not in (0, 1, 2) or lam not in (1, -1):
                raise BadInput("removed: an outside proof is [-1, axis, +-1]")
            row = P[c2]
            low = lam * sum(x * y for x, y in zip(row, m)) - h * sum(abs(x) for x in row)
            if not low > half:
                return False, f"removed cell {cell[:4]} is not outside the box"
            continue
        if isinstance(c1, bool) or isinstance(c2, bool) or not (isinstance(c1, int) and isinstance(c2, int)) \
                or not (0 <= c1 < len(forms) and 0 <= c2 < len(forms)):
            raise BadInput("removed: constraint indices out of range")
        lam = _num(lam, "removed: lambda")
        if not 0 <= lam <= 1:
            return False, f"removed cell {cell[:4]}: lambda {lam} is not in [0, 1]"
        key = (c1, c2, lam)
        if key not in combined:
            (Qa, ba, ca), (Qb, bb, cb) = forms[c1], forms[c2]
            combined[key] = ([[lam * x + (1 - lam) * y for x, y in zip(ra, rb)] for ra, rb in zip(Qa, Qb)],
                             [lam * x + (1 - lam) * y for x, y in zip(ba, bb)], lam * ca + (1 - lam) * cb)
        if not upper_bound(*combined[key], m, h) < -rtol:
            return False, f"removed cell {cell[:4]} is not proven invalid (constraints {c1}, {c2})"
    # 4. the start's and the goal's groups of kept cells do not touch
    w_goal = [sum(Pinv[i][k] * q_goal[k] for k in range(3)) for i in range(3)]
    starts = [n for n, c in enumerate(kept) if _contains(c, [F(0)] * 3)]
    goals = {n for n, c in enumerate(kept) if _contains(c, w_goal)}
    if not starts:
        return False, "the start lies in no kept cell"
    if not goals:
        return False, "the goal lies in no kept cell"
    reach = _group(kept, starts)
    if reach & goals:
        return False, "a chain of touching kept cells joins the start to the goal"
    return True, (f"valid: no path of valid states from rest to the goal inside |q_i| <= {float(box):g} |q_goal| "
                  f"({len(kept)} kept and {len(removed)} removed cells, rtol {float(rtol):g})")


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
    except BadInput as exc:
        return 2, f"{path}: {exc}"
    return (0 if ok else 1), f"{path}: {msg}"


if __name__ == "__main__":
    if len(sys.argv) != 2:
        print("usage: python -m fingerlift.certcheck CERTIFICATE.json", file=sys.stderr)
        sys.exit(2)
    rc, message = check_file(sys.argv[1])
    print(message)
    sys.exit(rc)
