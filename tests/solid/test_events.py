"""The event-driven contact algorithm (fingerlift.solid.events) gives the same outcomes on any CPU.

NumPy's sums and OpenBLAS's products differ at round-off from one CPU (and one kernel choice) to
another; the mode decisions must not follow them. The slow test reruns the notch motions of
tests/solid/test_between_nodes.py in subprocesses under several NumPy CPU dispatch and BLAS kernel
settings (tests/solid/contact_outcomes.py) and compares what they report: completion, why a
motion stopped, the final contact set and the fingers' forces, and checker failures.

The fast tests pin behaviour of the module that the other contact tests leave open (found by the
mutation runner, tools/mutants.py; docs/mutation.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from contact_reference import small_ellipse

from fingerlift.solid.contact import ContactError
from fingerlift.solid.events import touching_state

HERE = Path(__file__).resolve().parent
SRC = HERE.parents[1] / "src"

#: The settings tried (besides the machine's default): one BLAS thread or two, the Haswell,
#: Sandybridge and Prescott kernels of OpenBLAS, and NumPy's SIMD dispatch without AVX-512 or AVX2
#: (a setting that names a feature the CPU lacks changes nothing, harmlessly).
SETTINGS = [
    {"OPENBLAS_NUM_THREADS": "1"},
    {"OPENBLAS_CORETYPE": "Haswell"},
    {"OPENBLAS_CORETYPE": "Sandybridge", "OPENBLAS_NUM_THREADS": "1"},
    {"NPY_DISABLE_CPU_FEATURES": "AVX512F AVX512_SKX", "OPENBLAS_CORETYPE": "Haswell", "OPENBLAS_NUM_THREADS": "1"},
    {"NPY_DISABLE_CPU_FEATURES": "AVX2 FMA3", "OPENBLAS_CORETYPE": "Prescott"},
]


def outcomes(extra: dict) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env.update(extra)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, str(HERE / "contact_outcomes.py")], env=env, capture_output=True,
                         text=True, timeout=1800)
    assert out.returncode == 0, f"{extra}: {out.stderr[-2000:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow  # a minute of CPU per setting
def test_contact_outcomes_do_not_depend_on_cpu_dispatch_or_blas_kernels():
    """Every setting gives the default's outcomes; and those are the physics the tests assert: every
    notch motion at mu = 0, 0.2 and 0.3 completes, no state fails the checker, and lifted by both
    fingertips the fingers carry the weight."""
    ref = outcomes({})
    for mu, rows in ref.items():
        for row in rows:
            assert row["t"] == 1.0 and row["violation"] is None, (mu, row)
            assert row["checker_failures"] == 0, (mu, row)
        assert rows[1]["finger_force_over_weight"] == pytest.approx([0.0, 1.0], abs=1e-6)
    for extra in SETTINGS:
        assert outcomes(extra) == ref, extra


def test_a_fingertip_on_a_node_that_touches_the_table_is_refused_with_that_reason():
    """A finger placed on a table contact (or on the other finger's node) is refused, and the
    message names that cause rather than a consequence (a fingertip cutting into the table)."""
    obj, rest, model, fingers = small_ellipse()
    table = int(np.asarray(rest.table_nodes)[0])
    with pytest.raises(ContactError, match="touches the table or the other finger"):
        touching_state(model, rest, (table, fingers[1]))
    with pytest.raises(ContactError, match="touches the table or the other finger"):
        touching_state(model, rest, (fingers[0], fingers[0]))
