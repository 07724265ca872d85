"""The Python module's tests (Debian's python3-pytest; `make test` runs them through ctest).

SEMFUSE_TEST_SEQUENCE: a short simulated sequence (the cli.simulate fixture),
SEMFUSE_TEST_BAG: an MCAP with its .topics.yaml (the cli.export_bag fixture),
SEMFUSE_SHARED_DATA: ../shared/data (the real scans; those tests skip where it is absent, and
fail instead under SEMFUSE_REQUIRE_SHARED=1).
"""
import json
import math
import os
import pathlib

import numpy as np
import pytest

import semfuse

SEQUENCE = os.environ.get("SEMFUSE_TEST_SEQUENCE", "")
BAG = os.environ.get("SEMFUSE_TEST_BAG", "")
SHARED = pathlib.Path(os.environ.get("SEMFUSE_SHARED_DATA", "/nonexistent"))
REQUIRE_SHARED = os.environ.get("SEMFUSE_REQUIRE_SHARED") == "1"


def shared(folder):
    """The real-data folder, or a skip; a failure where SEMFUSE_REQUIRE_SHARED=1 (CI has the data)."""
    path = SHARED / folder
    if not path.is_dir():
        if REQUIRE_SHARED:
            pytest.fail(f"{path} absent, and SEMFUSE_REQUIRE_SHARED=1")
        pytest.skip(f"{path} absent")
    return path


@pytest.fixture(scope="module")
def space():
    return semfuse.LabelSpace.semfuse15()


@pytest.fixture(scope="module")
def sequence():
    assert SEQUENCE, "SEMFUSE_TEST_SEQUENCE is not set"
    return semfuse.Sequence.open(SEQUENCE)


def test_every_public_function_has_a_docstring():
    missing = []
    for name in dir(semfuse):
        if name.startswith("__"):
            continue
        obj = getattr(semfuse, name)
        if callable(obj) and not (obj.__doc__ or "").strip():
            missing.append(name)
        own_members = isinstance(obj, type) and not issubclass(obj, BaseException)  # not OSError's
        for member in dir(obj) if own_members else []:
            if member.startswith("_"):
                continue
            attr = getattr(obj, member)
            if not (getattr(attr, "__doc__", "") or "").strip():
                missing.append(name + "." + member)
    assert not missing, missing


def test_label_space(space):
    assert len(space) == 15 and space.name == "semfuse15"
    assert space.names[space.id("car")] == "car"
    assert space.colors.shape == (15, 3) and space.colors.dtype == np.uint8
    assert space.is_ground(space.id("road")) and not space.is_ground(space.id("car"))
    assert space.is_dynamic(space.id("person"))
    assert "semantickitti" in space.mapping_names
    mapped = space.map_external("semantickitti", np.array([10, 40, 70], dtype=np.uint32))  # car, road, vegetation
    assert [space.name_of(int(c)) for c in mapped] == ["car", "road", "vegetation"]
    with pytest.raises(IndexError, match="class 'nope' not in label space 'semfuse15'"):
        space.id("nope")


def test_point_cloud_views_share_the_cloud_memory():
    xyz = np.arange(30, dtype=np.float32).reshape(10, 3)
    cloud = semfuse.PointCloud(xyz, intensity=np.ones(10), labels=np.full(10, 11, dtype=np.uint8), stamp=2.5)
    assert len(cloud) == 10 and cloud.stamp == 2.5
    view = cloud.positions
    assert view.shape == (10, 3) and not view.flags.owndata  # no copy
    view[0] = (7, 8, 9)
    assert tuple(cloud.positions[0]) == (7, 8, 9)
    assert cloud.labels.tolist() == [11] * 10
    with pytest.raises(ValueError, match=r"positions: expected an N x 3 array, got shape \(10, 2\)"):
        semfuse.PointCloud(np.zeros((10, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="intensity: expected 10 values"):
        semfuse.PointCloud(xyz, intensity=np.ones(3))


def test_kitti_and_ply_files(tmp_path, space):
    pts = np.array([[1, 2, 3, 0.5], [4, 5, 6, 0.25]], dtype=np.float32)
    pts.tofile(tmp_path / "000000.bin")
    cloud = semfuse.read_kitti_bin(tmp_path / "000000.bin")
    assert np.array_equal(cloud.positions, pts[:, :3]) and np.allclose(cloud.intensity, pts[:, 3])
    cloud.labels = np.array([space.id("car"), space.id("road")], dtype=np.uint8)
    semfuse.write_ply(tmp_path / "c.ply", cloud, space)
    back = semfuse.read_ply(tmp_path / "c.ply")
    assert np.array_equal(back.positions, cloud.positions) and back.labels.tolist() == cloud.labels.tolist()
    (tmp_path / "bad.bin").write_bytes(b"\0" * 10)
    with pytest.raises(semfuse.FileError, match="bad.bin"):
        semfuse.read_kitti_bin(tmp_path / "bad.bin")


def test_real_semantickitti_scan(space):
    scan = shared("semantickitti_seq01")
    cloud = semfuse.read_kitti_bin(scan / "velodyne" / "000000.bin")
    semantic, instance = semfuse.read_kitti_labels(scan / "labels" / "000000.label", len(cloud))
    assert len(semantic) == len(cloud) > 80000
    labels = space.map_external("semantickitti", semantic)
    assert (labels != 255).mean() > 0.9


def test_real_ouster_pcaps():
    # Every recording in ../shared; the OS-1's holds one partial frame (128 of 1024 columns).
    points = {}
    for pcap in sorted(shared("ouster_more").glob("*.pcap")) + sorted(shared("ouster_os0_128").glob("*.pcap")):
        clouds = semfuse.read_ouster_pcap(pcap, pcap.with_suffix(".json"))
        assert len(clouds) >= 1 and np.isfinite(clouds[0].positions).all()
        points[pcap.name.split("_")[0]] = (len(clouds[0]), len(semfuse.read_ouster_pcap(pcap, pcap.with_suffix(".json"), complete_only=True)))
    assert points == {"OS-1-128": (16373, 0), "OS-2-128-U1": (119682, 1), "OS-0-128-U1": (97299, 1)}


def test_sequence(sequence):
    assert sequence.lidars[0]["scans"] == 5
    cams = sequence.cameras
    assert {c["kind"] for c in cams} == {"rgbd", "thermal"}
    scan = sequence.scan(0)
    assert len(scan) > 1000 and scan.positions.dtype == np.float32
    rgb = sequence.image(cams[0]["name"], "rgb", 0)
    assert rgb.shape == (cams[0]["height"], cams[0]["width"], 3) and rgb.dtype == np.uint8
    stamps, poses = sequence.trajectory()
    assert poses.shape == (len(stamps), 4, 4)
    assert np.allclose(sequence.pose_at(stamps[0]), poses[0])
    with pytest.raises(IndexError, match="scan 99: .* has 5 scans"):
        sequence.scan(99)


def test_fusion_and_map(sequence, space, tmp_path):
    fusion = semfuse.ScanFusion(sequence, space)
    assert fusion.num_scans == 5
    inputs = fusion.load(2)
    assert len(inputs.cameras) == len(sequence.cameras)
    fused = fusion.fuse(inputs)
    lidar_only = fusion.fuse(inputs, mode="lidar-only")
    assert fused.cloud.log_probs.shape == (len(inputs.cloud), 15)
    seen = fused.in_camera
    assert 0 < seen.sum() < len(seen)
    truth = inputs.cloud.labels
    scores = {}
    for name, result in (("fused", fused), ("lidar", lidar_only)):
        cm = semfuse.ConfusionMatrix(15)
        cm.add(truth[seen], result.cloud.argmax_labels()[seen])
        scores[name] = cm.mean_iou()
    assert scores["fused"] > scores["lidar"]  # the cameras help where they see (the paper's Table 3)
    with pytest.raises(ValueError, match="camera-only"):
        fusion.fuse(inputs, mode="sideways")

    world = fusion.deskew(fused.cloud)
    m = semfuse.SemanticMap(voxel_size=0.25, classes=15)
    m.integrate(world)
    assert len(m) > 100 and m.stats["scans"] == 1
    v = m.voxels()
    assert v["centers"].shape == (len(m), 3) and v["labels"].shape == (len(m),)
    p = v["centers"][0]
    at = m.at(p)
    assert at["index"] == v["index"][0] and at["label"] == v["labels"][0]
    assert m.at((1e5, 0, 0)) is None
    lp = m.log_probs()
    assert np.allclose(np.exp(lp).sum(axis=1), 1, atol=1e-4)
    m.save(tmp_path / "m.sfmap")
    m.save_compact(tmp_path / "m_compact.sfmap")
    assert semfuse.SemanticMap.load(tmp_path / "m.sfmap").identical(m)
    assert len(semfuse.SemanticMap.load(tmp_path / "m_compact.sfmap")) == len(m)
    m.export_ply(tmp_path / "m.ply", space)
    assert len(semfuse.read_ply(tmp_path / "m.ply")) == len(m)
    (tmp_path / "cut.sfmap").write_bytes((tmp_path / "m.sfmap").read_bytes()[:100])
    with pytest.raises(semfuse.FileError, match="cut.sfmap"):
        semfuse.SemanticMap.load(tmp_path / "cut.sfmap")
    with pytest.raises(ValueError, match="T_W_S: expected a 4 x 4 matrix"):
        m.integrate(world, np.eye(3))


def test_confusion_matrix():
    cm = semfuse.ConfusionMatrix(3)
    cm.add(np.array([0, 0, 1, 1, 255], dtype=np.uint8), np.array([0, 1, 1, 1, 0], dtype=np.uint8))
    iou = cm.iou()
    assert iou[0] == pytest.approx(0.5) and iou[1] == pytest.approx(2 / 3) and math.isnan(iou[2])
    assert cm.mean_iou() == pytest.approx((0.5 + 2 / 3) / 2)
    assert cm.matrix().tolist() == [[1, 1, 0], [0, 2, 0], [0, 0, 0]]
    with pytest.raises(ValueError, match="2 ground-truth labels, 1 predictions"):
        cm.add(np.zeros(2, dtype=np.uint8), np.zeros(1, dtype=np.uint8))


def test_pipeline_evaluation_and_view(sequence, tmp_path):
    phases = []
    metrics = semfuse.run(sequence=SEQUENCE, out=str(tmp_path / "run"), progress=lambda d, t, p: phases.append(p))
    assert "pipeline" in phases
    assert metrics["map"]["voxels"] > 0
    assert json.loads((tmp_path / "run" / "metrics.json").read_text()) == metrics
    names = {r["name"] for r in metrics["results"]}
    assert any("fused" in n for n in names)
    ev = semfuse.evaluate_sequence(SEQUENCE, str(tmp_path / "eval"), last=3)
    assert ev["scans"] == 3
    files = semfuse.write_view(tmp_path / "run", tmp_path / "view")
    assert (tmp_path / "view" / "index.html") in files
    with pytest.raises(ValueError, match="give either sequence or bag"):
        semfuse.run(out=str(tmp_path / "none"))
    with pytest.raises(RuntimeError, match="progress callback: .*ZeroDivisionError"):
        semfuse.run(sequence=SEQUENCE, out=str(tmp_path / "run2"), progress=lambda d, t, p: 1 / 0)


def test_bag_as_a_sequence(sequence):
    assert BAG, "SEMFUSE_TEST_BAG is not set"
    bag = semfuse.Sequence.open_bag(BAG)
    assert bag.lidars[0]["scans"] == sequence.lidars[0]["scans"]
    a, b = bag.scan(1), sequence.scan(1)
    assert len(a) == len(b)
    assert np.allclose(a.positions, b.positions, atol=1e-3)
