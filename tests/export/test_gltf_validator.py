"""The Khronos glTF-Validator as a check of GLB/glTF exports.

For now the assets are made with trimesh (the exporter woodbake uses); the
same ``validate_gltf``/``assert_valid_gltf`` helpers take any path, e.g. a
GLB written by woodbake's bake API.
"""

from pathlib import Path

import pytest

import external as ext


@pytest.fixture(scope="module")
def box_mesh():
    return ext.textured_box()


@pytest.fixture(scope="module")
def box_glb(box_mesh, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("glb") / "box.glb"
    box_mesh.export(path)
    return path


def _codes(report, max_severity=3):
    return [m["code"] for m in report["issues"]["messages"] if m["severity"] <= max_severity]


def test_trimesh_textured_glb_is_valid(box_glb):
    report = ext.assert_valid_gltf(box_glb)
    assert report["issues"]["numErrors"] == 0
    assert report["issues"]["numWarnings"] == 0
    info = report["info"]
    assert info["version"] == "2.0"
    assert info["hasTextures"] is True
    assert info["materialCount"] == 1
    images = [r["image"] for r in info["resources"] if "image" in r]
    assert images and images[0]["width"] == 256 and images[0]["height"] == 128
    # Known, harmless: trimesh leaves bufferView.target unset (a hint, severity 3).
    assert set(_codes(report)) <= {"BUFFER_VIEW_TARGET_MISSING"}, ext.issue_summary(report)


def test_gltf_with_external_resources_is_valid(box_mesh, tmp_path):
    """A .gltf whose buffers are separate files: exercises the resource loader."""
    path = tmp_path / "box.gltf"
    box_mesh.export(path)
    bins = sorted(tmp_path.glob("*.bin"))
    assert bins, "trimesh was expected to write external .bin buffers"
    report = ext.assert_valid_gltf(path)
    assert len(report["info"]["resources"]) >= len(bins)
    assert {r["storage"] for r in report["info"]["resources"]} >= {"external"}


def test_missing_external_resource_is_an_error(box_mesh, tmp_path):
    path = tmp_path / "box.gltf"
    box_mesh.export(path)
    sorted(tmp_path.glob("*.bin"))[0].unlink()
    report = ext.validate_gltf(path)
    assert report["issues"]["numErrors"] >= 1, ext.issue_summary(report)
    with pytest.raises(AssertionError, match="glTF-Validator"):
        ext.assert_valid_gltf(path)


def test_truncated_glb_reports_errors(box_glb, tmp_path):
    data = box_glb.read_bytes()
    broken = tmp_path / "truncated.glb"
    broken.write_bytes(data[: len(data) // 2])
    report = ext.validate_gltf(broken)
    assert report["issues"]["numErrors"] >= 1, ext.issue_summary(report)
    assert any(c.startswith("GLB_") for c in _codes(report, 0)), ext.issue_summary(report)
    with pytest.raises(AssertionError, match="errors"):
        ext.assert_valid_gltf(broken)


def test_not_gltf_at_all_reports_errors(tmp_path):
    junk = tmp_path / "junk.glb"
    junk.write_bytes(b"this is not a GLB file")
    report = ext.validate_gltf(junk)
    assert report["issues"]["numErrors"] >= 1


def test_corrupt_accessor_reports_errors(box_mesh, tmp_path):
    """A GLB whose JSON points an accessor past its buffer: the check sees content, not just framing."""
    import json
    import struct

    path = tmp_path / "box.glb"
    box_mesh.export(path)
    data = bytearray(path.read_bytes())
    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + json_len].decode("utf-8"))
    doc["accessors"][0]["count"] *= 1000
    text = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)
    rest = data[20 + json_len:]
    out = bytearray(struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + len(rest)))
    out += struct.pack("<II", len(text), 0x4E4F534A) + text + rest
    broken = tmp_path / "bad_accessor.glb"
    broken.write_bytes(bytes(out))
    report = ext.validate_gltf(broken)
    assert report["issues"]["numErrors"] >= 1, ext.issue_summary(report)
