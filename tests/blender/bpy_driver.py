"""Run inside the bpy venv's Python (tests/blender/test_extension.py starts it): install the extension's
zip headless, build a scene, run Bake Wood, and write what happened as JSON.

    python bpy_driver.py validate ZIP OUT.json
    python bpy_driver.py bake ZIP WOODBAKE SCENE OUT.json [--set NAME=VALUE ...] [--work DIR] [--mode MODE]
    python bpy_driver.py import ASSET.glb OUT.json      (Blender's own glTF importer, no extension)

SCENE is cube (the factory default scene), stool (examples/stool.obj) or parented (a rotated, scaled
parent and a child with a modifier); MODE is op (the operator, EXEC_DEFAULT), poll (the operator's
operator driven as the interface drives it: invoke, then a timer event after another) or modal-cancel
(the same, with Esc pressed while woodbake runs).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import bpy
import numpy as np

ROOT = Path(__file__).resolve().parents[2]


def install(zip_path: str) -> None:
    result = bpy.ops.extensions.package_install_files(filepath=os.path.abspath(zip_path), repo="user_default", enable_on_install=True)
    assert result == {"FINISHED"}, result
    assert hasattr(bpy.ops.object, "woodbake_bake"), "the extension did not register its operator"


def build_scene(name: str) -> list:
    """The scene and the objects to select."""
    bpy.ops.wm.read_factory_settings(use_empty=False)
    if name == "cube":
        return [bpy.data.objects["Cube"]]
    if name == "stool":
        bpy.data.objects.remove(bpy.data.objects["Cube"])
        bpy.ops.wm.obj_import(filepath=str(ROOT / "examples" / "stool.obj"))
        return [o for o in bpy.context.selected_objects if o.type == "MESH"]
    if name == "parented":
        bpy.data.objects.remove(bpy.data.objects["Cube"])
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0.3, -0.2, 0.5), rotation=(0.3, 0.1, 0.7))
        base = bpy.context.active_object
        base.name, base.scale = "Base", (1.0, 0.6, 0.3)
        bpy.ops.mesh.primitive_cylinder_add(radius=0.05, depth=0.6, location=(0.5, 0.1, 1.0), rotation=(0.2, 0.0, 0.4))
        post = bpy.context.active_object
        post.name = "Post"
        post.modifiers.new("bevel", "BEVEL").width = 0.01
        post.parent = base
        post.matrix_parent_inverse = base.matrix_world.inverted()
        post.location.x += 0.1          # a child moved after parenting: its local matrix is not its world one
        bpy.context.view_layer.update()
        return [base, post]
    raise SystemExit(f"unknown scene {name}")


def evaluated_world(obj) -> np.ndarray:
    """The object's vertices as rendered: modifiers applied, world space."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    mesh = ev.to_mesh()
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    ev.to_mesh_clear()
    m = np.array(obj.matrix_world)
    return co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]


def normals_against_faces(mesh) -> int:
    """How many polygons have shading normals pointing against their winding (rendered black)."""
    n = np.empty(len(mesh.loops) * 3)
    mesh.corner_normals.foreach_get("vector", n)
    n = n.reshape(-1, 3)
    bad = 0
    for poly in mesh.polygons:
        mean = n[poly.loop_start:poly.loop_start + poly.loop_total].mean(0)
        bad += float(np.dot(mean, poly.normal)) < 0
    return int(bad)


def snapshot() -> dict:
    """Everything the bake may or may not change, per object and in counts."""
    objs = {}
    for o in bpy.data.objects:
        rec = {"type": o.type, "parent": o.parent.name if o.parent else None,
               "matrix_world": [list(r) for r in o.matrix_world], "collections": sorted(c.name for c in o.users_collection),
               "data": o.data.name if o.data else None, "modifiers": len(o.modifiers),
               "selected": o.select_get()}
        if o.type == "MESH":
            w = evaluated_world(o)
            rec |= {"bbox": [w.min(0).tolist(), w.max(0).tolist()], "vertices": len(o.data.vertices),
                    "normals_against_faces": normals_against_faces(o.data),
                    "uv_layers": [uv.name for uv in o.data.uv_layers],
                    "materials": [m.name if m else None for m in o.data.materials]}
        objs[o.name] = rec
    counts = {k: len(getattr(bpy.data, k)) for k in ("objects", "meshes", "materials", "images", "collections")}
    active = bpy.context.view_layer.objects.active
    return {"objects": objs, "counts": counts, "active": active.name if active else None}


def materials_of(objects, out_dir: Path) -> dict:
    """Per wood material: its image nodes, the Principled input each feeds, the base colour pixels (saved)."""
    out = {}
    for obj in objects:
        for mat in obj.data.materials:
            if mat is None or mat.name in out or not mat.node_tree:
                continue
            nodes = []
            bsdf = next((n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED"), None)
            for n in mat.node_tree.nodes:
                if n.type == "TEX_IMAGE" and n.image is not None:
                    nodes.append({"image": n.image.name, "size": list(n.image.size), "packed": n.image.packed_file is not None,
                                  "colorspace": n.image.colorspace_settings.name, "label": n.label})
            fed = sorted({link.to_socket.name for link in mat.node_tree.links if link.to_node == bsdf})
            base = next((link.from_node for link in mat.node_tree.links
                         if link.to_node == bsdf and link.to_socket.name == "Base Color"), None)
            base_file = None
            if base is not None and base.type == "TEX_IMAGE":
                w, h = base.image.size
                px = np.empty(w * h * 4, np.float32)
                base.image.pixels.foreach_get(px)
                px = px.reshape(h, w, 4)[::-1, :, :3]             # Blender's rows go bottom-up
                base_file = str(out_dir / f"base_{len(out)}.npy")
                np.save(base_file, np.round(px * 255).astype(np.uint8))
            out[mat.name] = {"images": nodes, "bsdf_inputs": fed, "base_npy": base_file,
                             "coat_weight": bsdf.inputs["Coat Weight"].default_value if bsdf else None}
    return out


class Window:
    """The window manager and workspace of a modal run, recording the status bar and the progress."""

    def __init__(self):
        self.status, self.progress, self.timers = [], [], 0

    def status_text_set(self, text):
        self.status.append(text)

    def progress_begin(self, lo, hi):
        self.progress.append("begin")

    def progress_update(self, value):
        self.progress.append(value)

    def progress_end(self):
        self.progress.append("end")

    def event_timer_add(self, step, window=None):
        self.timers += 1
        return "timer"

    def event_timer_remove(self, timer):
        self.timers -= 1

    def modal_handler_add(self, op):
        pass


class Context:
    """bpy.context with a recording window manager and workspace (the bpy module has no window)."""

    def __init__(self, window: Window):
        self._window = window

    window = None

    def __getattr__(self, name):
        if name in ("window_manager", "workspace"):
            return self._window
        return getattr(bpy.context, name)


class Event:
    def __init__(self, type, value="NOTHING"):
        self.type, self.value = type, value


def run_modal(op_class, args, record: dict, t0: float) -> None:
    """The operator as the interface runs it: invoke, then modal() on every timer event (Esc in
    modal-cancel mode), with its own functions on a stand-in operator."""
    names = ("invoke", "modal", "cancel", "_start", "_end", "_stop", "_status")
    Op = type("Op", (), {n: getattr(op_class, n) for n in names} | {"_running": False, "work_dir": args.work})
    op = Op()
    op.report = lambda kind, text: record["reports"].append(text)
    win = Window()
    ctx = Context(win)
    state = op.invoke(ctx, None)
    job = getattr(op, "_job", None)
    record["pid"] = job.bake.proc.pid if job else None
    while state == {"RUNNING_MODAL"}:
        time.sleep(0.2)
        if args.mode == "modal-cancel" and time.monotonic() - t0 > args.cancel_after:
            state = op.modal(ctx, Event("ESC", "PRESS"))
        else:
            state = op.modal(ctx, Event("TIMER"))
        record["fractions"].append(job.bake.fraction)
    record["result"] = sorted(state)
    record["status"], record["progress"], record["timers_left"] = win.status, win.progress, win.timers
    record["running_after"] = Op._running
    record["final_fraction"] = job.bake.fraction if job else None
    record["returncode"] = job.bake.returncode if job else None
    record["work_dir_exists"] = os.path.isdir(job.dir) if job else None


def run_bake(args) -> dict:
    targets = build_scene(args.scene)         # factory settings first: they would disable the extension
    names = [o.name for o in targets]
    install(args.zip)
    addon = next(a for a in bpy.context.preferences.addons if a.module.endswith(".woodbake"))
    addon.preferences.woodbake_path = args.woodbake
    targets = [bpy.data.objects[n] for n in names]
    for o in bpy.context.view_layer.objects:
        o.select_set(o in targets)
    bpy.context.view_layer.objects.active = targets[0]
    settings = bpy.context.scene.woodbake
    for item in args.set:
        name, _, value = item.partition("=")
        kind = type(getattr(settings, name))
        setattr(settings, name, kind(value) if kind is not str else value)
    before = snapshot()
    record = {"before": before, "reports": [], "result": None, "fractions": [], "stages": []}
    t0 = time.monotonic()
    if args.mode == "op":
        try:
            record["result"] = sorted(bpy.ops.object.woodbake_bake(work_dir=args.work))
        except RuntimeError as exc:            # an ERROR report of the operator raises here, its text the report
            record["result"] = ["ERROR"]
            record["reports"] = [ln for ln in str(exc).splitlines() if ln.strip()]
    else:
        run_modal(sys.modules[addon.module + ".ops"].WOODBAKE_OT_bake, args, record, t0)
    record["seconds"] = time.monotonic() - t0
    record["after"] = snapshot()
    objs = [bpy.data.objects[n] for n in names if n in bpy.data.objects]
    record["materials"] = materials_of(objs, Path(args.out).parent)
    record["selected"] = names
    return record


def run_validate(args) -> dict:
    import bl_pkg.bl_extension_cli as cli   # Blender's own `blender --command extension` handler
    return {"validate_zip": cli.cli_extension_handler(["validate", args.zip])}


def run_import(args) -> dict:
    """Blender's glTF importer on a woodbake GLB: what it reports and the materials it made."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.import_scene.gltf(filepath=os.path.abspath(args.asset))
    objs = [o for o in bpy.data.objects if o.type == "MESH"]
    return {"result": sorted(result), "meshes": len(objs), "materials": materials_of(objs, Path(args.out).parent)}


def main() -> None:
    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="what", required=True)
    v = sub.add_parser("validate")
    v.add_argument("zip")
    v.add_argument("out")
    b = sub.add_parser("bake")
    for name in ("zip", "woodbake", "scene", "out"):
        b.add_argument(name)
    b.add_argument("--set", action="append", default=[])
    b.add_argument("--work", default="")
    b.add_argument("--mode", choices=("op", "modal", "modal-cancel"), default="op")
    b.add_argument("--cancel-after", type=float, default=1.0)
    i = sub.add_parser("import")
    i.add_argument("asset")
    i.add_argument("out")
    args = p.parse_args()
    record = {"validate": run_validate, "bake": run_bake, "import": run_import}[args.what](args)
    Path(args.out).write_text(json.dumps(record, indent=1))


if __name__ == "__main__":
    main()
