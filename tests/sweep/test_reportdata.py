"""What every sweep report reads from a store (fingerlift.sweep.reportdata): a store written row by
row here, so that what is swept, excluded, missing or incomplete is known by construction, and the
CSV tables read back against the rows written."""

from __future__ import annotations

import csv

import pytest
from stores import ring, write_store
from stores import row as trial_row

from fingerlift.sweep import placements
from fingerlift.sweep.reportdata import EXCLUDED_COLUMNS, StoreData, write_csv
from fingerlift.sweep.rows import Exclusion, SweepOptions, TrialRow

#: 6 candidate nodes of the 24-node ring, 15 placements, 2 trials each.
OPTIONS = SweepOptions(stride=4, trials=2)


def row(pair, trial, planned):
    return trial_row(pair, trial, planned)


@pytest.fixture(scope="module")
def scenario():
    return ring()


def store_with(tmp_path, scenario, swept: int, excluded: int, incomplete: int):
    """A store whose first ``swept`` placements have both trials, the next ``excluded`` are
    excluded and the next ``incomplete`` have trial 0 only; the rest are not swept."""
    every = placements(scenario, OPTIONS.stride)
    done = every[:swept]
    cut = every[swept:swept + excluded]
    half = every[swept + excluded:swept + excluded + incomplete]
    path = write_store(tmp_path / "s.sqlite", scenario, OPTIONS,
                       [row(p, t, (p[0] + t) % 2 == 0) for p in done for t in range(2)] + [row(p, 0, True) for p in half],
                       [Exclusion(*p, "contact", f"pair {p}") for p in cut])
    return path, every, done, cut, half


def test_a_partial_store_counts_what_is_missing(tmp_path, scenario):
    path, every, done, cut, half = store_with(tmp_path, scenario, swept=6, excluded=2, incomplete=1)
    data = StoreData(path)
    assert (data.scenario.name, data.options) == (scenario.name, OPTIONS)
    assert len(data.rows) == 2 * len(done) + len(half) and len(data.exclusions) == len(cut)
    assert sorted((s.finger1, s.finger2) for s in data.stats) == sorted(done + half)
    data.mark_swept(every)
    assert sorted(data.unswept) == sorted(every[len(done) + len(cut) + len(half):])
    assert [(s.finger1, s.finger2) for s in data.incomplete] == half
    missing = len(every) - len(done) - len(cut) - len(half)
    assert data.partial() == (f"the store is partial: {missing} of {len(every)} placements not swept yet, 1 with "
                              "trials missing; rerun the same sweep command to finish it")


def test_a_complete_store_is_not_partial(tmp_path, scenario):
    every = placements(scenario, OPTIONS.stride)
    path, *_ = store_with(tmp_path, scenario, swept=len(every) - 3, excluded=3, incomplete=0)
    data = StoreData(path)
    data.mark_swept(every)
    assert data.unswept == [] and data.incomplete == [] and data.partial() is None


def test_the_tables_are_the_stores_rows(tmp_path, scenario):
    path, every, done, cut, half = store_with(tmp_path, scenario, swept=4, excluded=2, incomplete=0)
    out = tmp_path / "out"
    out.mkdir()
    paths = StoreData(path).write_tables(out)
    assert [p.name for p in paths] == ["rows.csv", "excluded.csv"]
    with open(paths[0], newline="", encoding="utf-8") as fh:
        back = list(csv.reader(fh))
    assert tuple(back[0]) == TrialRow._fields and len(back) == 2 * len(done) + 1
    written = {(r.finger1, r.finger2, r.trial): r for r in (row(p, t, (p[0] + t) % 2 == 0) for p in done for t in range(2))}
    for line in back[1:]:
        r = written[tuple(int(v) for v in line[:3])]
        assert line == ["" if v is None else str(v) for v in r]
    with open(paths[1], newline="", encoding="utf-8") as fh:
        ex = list(csv.reader(fh))
    assert tuple(ex[0]) == EXCLUDED_COLUMNS and sorted(ex[1:]) == sorted([str(p[0]), str(p[1]), "contact", f"pair {p}"]
                                                                          for p in cut)
    # columns in the order asked, not the dicts' own
    assert write_csv(tmp_path / "x.csv", ("b", "a"), [{"a": 1, "b": 2}]).read_text(encoding="utf-8").splitlines() \
        == ["b,a", "2,1"]
