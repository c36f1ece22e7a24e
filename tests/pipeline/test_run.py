"""The pipeline as data: the stage list reads as the README's pipeline, every value a stage takes is
given before it, one wrapper times and reports every stage, and a failure names its stage."""

from __future__ import annotations

import numpy as np
import pytest

from bake.errors import WoodbakeError
from bake.mesh import load as mesh_mod
from bake.options import BakeOptions
from bake.pipeline import FILE_STAGES, MESH_STAGES, Stage, bake_mesh, run_stages
from bake.pipeline.run import TIMINGS
from helpers import ROOT

BOX = ROOT / "examples" / "box.obj"
SMALL = BakeOptions(resolution=64, samples=1, padding=4, maps="base")


def test_the_stages_are_the_readme_pipeline_in_order():
    names = [s.name for s in FILE_STAGES]
    assert names == ["load", "specimen", "boards", "repair", "unwrap", "place", "enlarge", "raster", "bake", "pad",
                     "encode", "export"]
    assert [s.name for s in MESH_STAGES] == names[1:-2]
    assert TIMINGS == tuple(f"{n}_s" for n in names) + ("total_s",)


@pytest.mark.parametrize("pipeline,inputs", [
    (FILE_STAGES, {"input", "output", "options", "progress", "key", "suffix"}),
    (MESH_STAGES, {"loaded", "options", "progress", "key", "suffix"}),
])
def test_every_value_a_stage_takes_is_given_before_it(pipeline, inputs):
    known = set(inputs)
    for stage in pipeline:
        missing = set(stage.takes) - known
        assert not missing, f"stage {stage.name} takes {missing}, which nothing before it gives"
        known |= set(stage.gives)
    assert {"maps", "atlas", "cut", "log"} <= known


class Recorder:
    def __init__(self):
        self.events = []

    def started(self, stage, values):
        self.events.append(("started", stage))

    def finished(self, stage, values):
        self.events.append(("finished", stage, stage + "_s" in values["timings"]))


def test_one_wrapper_times_and_reports_every_stage_and_stops_where_told():
    watch = Recorder()
    values = {"loaded": mesh_mod.load(BOX), "options": SMALL, "suffix": ".obj", "progress": None, "key": None}
    run_stages(MESH_STAGES, values, watch, until="raster")
    ran = [s.name for s in MESH_STAGES][:[s.name for s in MESH_STAGES].index("raster") + 1]
    assert watch.events == [e for n in ran for e in (("started", n), ("finished", n, True))]
    assert set(values["timings"]) == {f"{n}_s" for n in ran}
    assert "plan" in values and "maps" not in values


def test_a_stage_inserted_into_the_list_runs_in_its_place():
    """A new stage is one more entry of the list: here one that inverts the padded colour."""
    invert = Stage("invert", lambda maps: type(maps)(255 - maps.colour, maps.mask, maps.evaluated, maps.filter),
                   ("maps",), ("maps",))
    mesh = mesh_mod.load(BOX)
    plain = bake_mesh(mesh, SMALL)
    values = run_stages((*MESH_STAGES, invert), {"loaded": mesh, "options": SMALL, "suffix": ".obj",
                                                 "progress": None, "key": None})
    assert np.array_equal(values["maps"].colour, 255 - plain.texture)
    assert "invert_s" in values["timings"]


def test_a_failure_names_its_stage_and_a_user_error_passes_unchanged():
    def broken(plan):
        raise ZeroDivisionError("boom")

    def refused(plan):
        raise WoodbakeError("a user's mistake: do this instead")

    base = {"loaded": mesh_mod.load(BOX), "options": SMALL, "suffix": ".obj", "progress": None, "key": None}
    mesh_to_plan = MESH_STAGES[:[s.name for s in MESH_STAGES].index("raster") + 1]
    with pytest.raises(ZeroDivisionError) as exc:
        run_stages((*mesh_to_plan, Stage("oops", broken, ("plan",), ("maps",))), dict(base))
    assert exc.value.woodbake_stage == "oops"
    with pytest.raises(WoodbakeError, match="^a user's mistake: do this instead$") as err:
        run_stages((*mesh_to_plan, Stage("oops", refused, ("plan",), ("maps",))), dict(base))
    assert not hasattr(err.value, "woodbake_stage")


def test_an_internal_error_line_names_the_stage(monkeypatch, tmp_path):
    """A bug in a stage is still one line (`bake.app.jobs.run_asset`), and it says which stage."""
    import bake.pipeline.run as run_mod
    from bake.app.jobs import run_asset

    def broken(atlas, cut, options):
        raise IndexError("index 7 is out of bounds")

    stages = tuple(Stage(s.name, broken, s.takes, s.gives) if s.name == "raster" else s for s in FILE_STAGES)
    monkeypatch.setattr(run_mod, "FILE_STAGES", stages)
    rec = run_asset(0, str(BOX), str(tmp_path / "box.glb"), SMALL)
    assert rec["status"] == "failed" and rec["exit_code"] == 1
    assert rec["error"] == ("internal error in the raster stage (IndexError: index 7 is out of bounds); "
                            "please report it"), rec["error"]
    assert not (tmp_path / "box.glb").exists()
