"""The certificates a sweep keeps: table ``certificates`` of the store, and re-checking them.

Every 'unreachable' or 'unreachable_within' row of ``verdicts`` has its certificate (the JSON of
:meth:`fingerlift.hollow.certify.Certificate.to_json`, zlib-compressed) in the table
``certificates`` (``finger1``, ``finger2``, ``data`` BLOB), written in the same transaction as the
verdict. :func:`check_store` re-checks them with the independent checker
(:mod:`fingerlift.certcheck`): ``fingerlift check-certificate STORE.sqlite [--sample N]``.
"""

from __future__ import annotations

import json
import random
import sqlite3
import zlib
from pathlib import Path

#: The verdicts that rest on a certificate.
PROVEN = ("unreachable", "unreachable_within")


def compress_certificate(certificate) -> bytes:
    """A certificate's JSON, compact and zlib-compressed (level 6)."""
    text = json.dumps(certificate.to_json(), separators=(",", ":"), allow_nan=False)
    return zlib.compress(text.encode("utf-8"), 6)


def read_certificate(data: bytes) -> dict:
    """The certificate (parsed JSON) from a stored blob."""
    return json.loads(zlib.decompress(data).decode("utf-8"))


def check_store(store: str | Path, sample: int | None = None, seed: int = 0) -> tuple[int, list[str]]:
    """Re-check the certificates of a store's proven verdicts (all, or a sample of ``sample``
    placements drawn with ``random.Random(seed)``).

    Returns (status, lines): status 0 when every checked verdict's certificate is valid, 1 when
    one is invalid or missing; lines one per failure and a summary last.
    """
    from ..certcheck import BadInput, check

    conn = sqlite3.connect(f"file:{Path(store)}?mode=ro", uri=True)
    try:
        rows = conn.execute("SELECT finger1, finger2, verdict FROM verdicts WHERE verdict IN (?, ?) "
                            "ORDER BY finger1, finger2", PROVEN).fetchall()
        try:
            blobs = {(a, b): d for a, b, d in conn.execute("SELECT finger1, finger2, data FROM certificates")}
        except sqlite3.OperationalError:
            blobs = {}  # a store made before certificates were kept
    finally:
        conn.close()
    if sample is not None and sample < len(rows):
        rows = sorted(random.Random(seed).sample(rows, sample))
    bad, lines = 0, []
    for f1, f2, verdict in rows:
        blob = blobs.get((f1, f2))
        if blob is None:
            bad += 1
            lines.append(f"({f1}, {f2}) {verdict}: no certificate stored")
            continue
        try:
            data = read_certificate(blob)
            ok, msg = check(data)
            if ok and data.get("verdict") != verdict:
                ok, msg = False, f"the certificate proves {data.get('verdict')!r}, the verdict says {verdict!r}"
            if ok and [data["placement"]["fingers"][0], data["placement"]["fingers"][1]] != [f1, f2]:
                ok, msg = False, "the certificate is another placement's"
        except (BadInput, ValueError, KeyError, TypeError, zlib.error) as exc:
            ok, msg = False, f"not a certificate: {exc}"
        if not ok:
            bad += 1
            lines.append(f"({f1}, {f2}) {verdict}: {msg}")
    lines.append(f"{len(rows) - bad} of {len(rows)} proven verdicts checked valid"
                 + (f" (a sample of {len(rows)})" if sample is not None else ""))
    return (1 if bad else 0), lines
