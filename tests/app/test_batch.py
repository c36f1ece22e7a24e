"""Batches: input expansion, output names, parallel jobs, failure isolation, the report,
--skip-existing and seeded per-asset placement (byte-identical across runs and --jobs)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import shared_path, tetra_obj, woodbake_subprocess

from bake import BakeOptions

from bake import bake_batch
from bake.app.batch import expand_inputs, options_hash, plan_outputs, sidecar_path
from bake.wood.placement import _unit

FAST = ["-r", "64", "--samples", "1", "--padding", "2"]
FAST_OPTS = dict(resolution=64, samples=1, padding=2)


def test_plan_outputs_handles_name_clashes(tmp_path):
    files = [Path("a.obj"), Path("a.ply"), Path("b.obj"), Path("sub/a.obj"), Path("A.PLY")]
    names = [p.name for p in plan_outputs(files, tmp_path)]
    assert names == ["a_obj_wood.glb", "a_ply_wood.glb", "b_wood.glb", "a_obj_wood_2.glb", "A_ply_wood_2.glb"]
    assert len({n.lower() for n in names}) == len(names)
    assert [p.name for p in plan_outputs([Path("x.stl")], tmp_path, "obj")] == ["x_wood.obj"]
    assert plan_outputs([Path("x.stl")], tmp_path / "y.gltf") == [tmp_path / "y.gltf"]


def test_expand_inputs_folders_patterns_duplicates(tmp_path):
    for n in ("b.obj", "a.PLY", "notes.txt", "c.glb"):
        (tmp_path / n).write_text("x")
    (tmp_path / "deeper").mkdir()
    (tmp_path / "deeper" / "d.obj").write_text("x")
    files, batch = expand_inputs([tmp_path])
    assert batch and [p.name for p in files] == ["a.PLY", "b.obj", "c.glb"]
    files, batch = expand_inputs([str(tmp_path / "*.obj"), tmp_path / "b.obj", tmp_path / "missing.obj"])
    assert batch and [p.name for p in files] == ["b.obj", "missing.obj"]
    files, batch = expand_inputs([tmp_path / "b.obj"])
    assert not batch
    from bake.errors import UsageError
    with pytest.raises(UsageError, match="no meshes"):
        expand_inputs([tmp_path / "deeper" / "*.ply"])


def test_placement_hash_is_stable_across_interpreters():
    """The draw uses sha256, not hash(): another interpreter with another hash seed agrees."""
    code = "from bake.wood.placement import _unit; print(repr([_unit(7, 'chair.obj', i) for i in range(4)]))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**os.environ, "PYTHONHASHSEED": "12345"}).stdout.strip()
    assert out == repr([_unit(7, "chair.obj", i) for i in range(4)])
    assert _unit(7, "chair.obj", 0) != _unit(8, "chair.obj", 0) != _unit(7, "table.obj", 0)


def test_batch_isolates_failures_and_is_byte_identical_across_runs_and_jobs(tmp_path):
    """One corrupt asset fails alone (exit 1, one stderr line, in the report); the others bake, and
    two --jobs 2 runs and a --jobs 1 run give the same bytes while the assets differ."""
    src = tmp_path / "src"
    src.mkdir()
    tetra_obj(src / "chair.obj")
    tetra_obj(src / "table.obj")
    (src / "broken.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage")
    outs = {}
    for run, jobs in (("a", 2), ("b", 2), ("c", 1)):
        out = tmp_path / run
        if run == "c":   # the API the CLI calls, in this process
            report = bake_batch([src], out, BakeOptions(**FAST_OPTS, random_placement=True, seed=3, max_tilt=20.0),
                                jobs=1)
        else:
            proc = woodbake_subprocess(src, "-o", out, *FAST, "--jobs", jobs, "--random-placement", "--seed", 3,
                             "--max-tilt", 20, "--report", tmp_path / f"{run}.json")
            assert proc.returncode == 1, proc.stderr
            errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("woodbake: error:")]
            assert len(errors) == 1 and "broken.glb" in errors[0], proc.stderr
            report = json.loads((tmp_path / f"{run}.json").read_text())
        assert report["totals"] == {**report["totals"], "assets": 3, "baked": 2, "failed": 1, "ok": False}
        assert report["jobs"] == jobs
        by_name = {Path(a["input"]).name: a for a in report["assets"]}
        assert by_name["broken.glb"]["status"] == "failed" and by_name["broken.glb"]["summary"] is None
        assert "broken.glb" in by_name["broken.glb"]["error"]
        for name in ("chair.obj", "table.obj"):
            rec = by_name[name]
            assert rec["status"] == "baked" and rec["error"] is None
            assert rec["outputs"] == [str(out / f"{Path(name).stem}_wood.glb")]
            rnd = rec["summary"]["placement"]["random"]
            assert rnd["key"] == name and rnd["seed"] == 3 and abs(rnd["drawn"]["tilt"]) <= 20
            assert rec["summary"]["placement"]["tilt"] == pytest.approx(rnd["tilt"])
        outs[run] = {p.name: p.read_bytes() for p in out.glob("*.glb")}
        assert sorted(outs[run]) == ["chair_wood.glb", "table_wood.glb"]
    assert outs["a"] == outs["b"] == outs["c"]
    # Same geometry, different names: different placements, so different textures.
    assert outs["a"]["chair_wood.glb"] != outs["a"]["table_wood.glb"]
    drawn = [a["summary"]["placement"]["random"]["drawn"] for a in json.loads((tmp_path / "a.json").read_text())["assets"]
             if a["summary"]]
    assert len(drawn) == 2 and drawn[0] != drawn[1]


def test_json_report_on_stdout_and_single_summary(tmp_path):
    src = tetra_obj(tmp_path / "one.obj")
    proc = woodbake_subprocess(src, "-o", tmp_path / "one.obj.glb", *FAST, "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["outputs"] == [str(tmp_path / "one.obj.glb")] and summary["placement"]["random"] is None
    proc = woodbake_subprocess(str(tmp_path / "*.obj"), "-o", tmp_path / "out", *FAST, "--json", "--format", "obj")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["totals"]["baked"] == 1 and report["assets"][0]["outputs"][0].endswith("one_wood.obj")
    assert (tmp_path / "out" / "one_wood.png").is_file()


def test_skip_existing(tmp_path):
    src = tetra_obj(tmp_path / "part.obj")
    out = tmp_path / "out"
    opts = BakeOptions(**FAST_OPTS)
    r1 = bake_batch([src], out, opts, skip_existing=True, jobs=1)
    assert [a["status"] for a in r1["assets"]] == ["baked"]
    glb = out / "part_wood.glb"
    side = json.loads(sidecar_path(glb).read_text())
    assert side["options_hash"] == options_hash(opts) == r1["options_hash"]
    r2 = bake_batch([src], out, opts, skip_existing=True)
    assert [a["status"] for a in r2["assets"]] == ["skipped"]
    assert r2["assets"][0]["summary"] == r1["assets"][0]["summary"] and r2["totals"]["ok"]
    r3 = bake_batch([src], out, BakeOptions(**FAST_OPTS, tilt=5.0), skip_existing=True)
    assert [a["status"] for a in r3["assets"]] == ["baked"]          # options changed
    r4 = bake_batch([src], out, BakeOptions(**FAST_OPTS, tilt=5.0), skip_existing=True)
    assert [a["status"] for a in r4["assets"]] == ["skipped"]
    future = time.time() + 5
    os.utime(src, (future, future))                                   # input newer than the output
    r5 = bake_batch([src], out, BakeOptions(**FAST_OPTS, tilt=5.0), skip_existing=True)
    assert [a["status"] for a in r5["assets"]] == ["baked"]
    # A bake without --skip-existing refreshes an existing sidecar, so it never vouches for stale options.
    bake_batch([src], out, opts)
    assert json.loads(sidecar_path(glb).read_text())["options_hash"] == options_hash(opts)


def test_shared_meshes_batch_with_a_corrupt_file(tmp_path):
    spot = shared_path("meshes", "spot.obj")
    duck = shared_path("meshes", "Duck.glb")
    bad = tmp_path / "truncated.obj"
    bad.write_bytes(spot.read_bytes()[:2000] + b"\nf 1/1 99999/2 3/3\n")
    report = bake_batch([spot, duck, bad], tmp_path / "out", BakeOptions(**FAST_OPTS, random_placement=True),
                        jobs=2, report=tmp_path / "r.json")
    status = {Path(a["input"]).name: a["status"] for a in report["assets"]}
    assert status == {"spot.obj": "baked", "Duck.glb": "baked", "truncated.obj": "failed"}, report["assets"]
    assert json.loads((tmp_path / "r.json").read_text())["totals"]["failed"] == 1
    # Duck.glb holds an unnamed camera node, which trimesh names at random: still the same bytes.
    again = bake_batch([duck], tmp_path / "again", BakeOptions(**FAST_OPTS, random_placement=True), jobs=1)
    assert Path(again["assets"][0]["outputs"][0]).read_bytes() == (tmp_path / "out" / "Duck_wood.glb").read_bytes()
