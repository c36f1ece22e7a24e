"""A fast subset of the hostile corpus (benchmarks/hostile.py: every 25th of its 300+ file cases, the
cases of the worst kinds, and a few fault runs): each must bake whole or be refused in one line, with
nothing left behind, nothing read from outside the case's folder, and a fault must not make the program
lie (a stale output kept, exit 0 without the output, a damaged cache left behind)."""

from __future__ import annotations

import importlib.util
import os

import pytest

from helpers import ROOT

_spec = importlib.util.spec_from_file_location("hostile", ROOT / "benchmarks" / "hostile.py")
hostile = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hostile)

CORPUS = hostile.cases()
FAULTS = dict(hostile.fault_cases())
WORST = ("gltf/cycle.glb", "gltf/nan_extras.glb", "gltf/scalar_position.glb", "obj/zero_based.obj",
         "obj/hex_float.obj", "special/specimen_fifo", "special/specimen_dev_zero", "specimen/header_20000.png",
         "gltf/instances_5000.glb", "special/obj_over_photo", "obj/mtllib_outside.obj")
SUBSET = sorted({c[0] for c in CORPUS[::25]} | set(WORST))
FAULT_SUBSET = ("fault/output_full_disk_obj", "fault/cache_home_full", "fault/kernel_cache_truncate_0",
                "fault/specimen_cache_during_0", "fault/signal_INT_obj_00", "fault/two_writers_obj_1",
                "fault/kill_rebake_glb_10")
NEEDS_MOUNT = ("full_disk", "readonly", "cache_home")


def test_the_corpus_is_big_enough():
    assert len(CORPUS) + len(FAULTS) >= 300 and len({c[0] for c in CORPUS}) == len(CORPUS)
    kinds = ("full_disk", "readonly", "cache_home", "kernel_cache", "specimen_cache_during", "signal",
             "two_writers", "kill_rebake")
    assert all(sum(k in f for f in FAULTS) >= 2 for k in kinds), sorted(FAULTS)


@pytest.mark.parametrize("name", SUBSET)
def test_hostile_case(tmp_path, name):
    case = next(c for c in CORPUS if c[0] == name)
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    outcome, last, rss, outside, _code = hostile.run_case(case, work, timeout=120)
    assert outcome in ("baked", "refused"), (outcome, last)
    assert not outside, outside
    assert rss < hostile.RSS_CAP, rss


@pytest.mark.parametrize("name", FAULT_SUBSET)
def test_fault_run(tmp_path, name):
    if any(k in name for k in NEEDS_MOUNT) and os.geteuid() != 0:
        pytest.skip("a full or read-only disk is a tmpfs mount: needs root")
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    planted = hostile._plant_outside(work)
    outcome, last, rss = FAULTS[name](work, 120)
    if outcome == "skipped":
        pytest.skip(last)
    assert outcome in ("baked", "refused"), (outcome, last)
    assert not hostile._outside_touched(planted, [work])
