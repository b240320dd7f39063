"""Part identification with one ART-1 network per part (empirobot.nets.part_identifier), on
frames drawn with cv2.fillPoly and seen through empirobot.vision.perceive."""

import math

import cv2
import numpy as np
import pytest

from empirobot.errors import ModelFileError
from empirobot.nets.part_identifier import Identification, PartIdentifier, canonical_pattern
from empirobot.vision import perceive


def outline(name: str) -> list[np.ndarray]:
    """Part outlines in pixels about the part's origin (first loop outside, then holes)."""
    if name == "A":  # hammer: handle 64 x 12, head 16 x 40 at the +x end
        return [
            np.array(
                [[-40, -6], [24, -6], [24, -20], [40, -20], [40, 20], [24, 20], [24, 6], [-40, 6]],
                float,
            )
        ]
    if name == "B":  # square frame 56 px with a 28 px square hole
        o = np.array([[-28, -28], [28, -28], [28, 28], [-28, 28]], float)
        return [o, o * 0.5]
    r = 34.0  # C: equilateral triangle
    return [np.array([[r * math.cos(a), r * math.sin(a)] for a in np.radians([90, 210, 330])])]


def frame(names: str, rng: np.random.Generator, noise: float = 8.0):
    """A BGR 640 x 480 frame: dark parts (grey 50) at random, separate positions and angles
    on a light table (200) with Gaussian noise; returns (frame, {name: (x, y)})."""
    h, w = 480, 640
    dark = np.zeros((h, w), np.uint8)
    where: dict[str, tuple[float, float]] = {}
    for name in names:
        for _ in range(200):
            cx, cy = rng.uniform(70, w - 70), rng.uniform(70, h - 70)
            if all(math.hypot(cx - x, cy - y) > 110 for x, y in where.values()):
                break
        where[name] = (cx, cy)
        a = rng.uniform(0, 2 * math.pi)
        R = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        m = np.zeros((h, w), np.uint8)
        for i, loop in enumerate(outline(name)):
            pts = np.round((loop @ R.T + (cx, cy)) * 16).astype(np.int32)
            cv2.fillPoly(m, [pts], 0 if i else 255, lineType=cv2.LINE_AA, shift=4)
        dark = np.maximum(dark, m)
    grey = 200.0 - 150.0 * dark / 255.0 + rng.normal(0, noise, (h, w))
    return cv2.cvtColor(np.clip(grey, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR), where


def seen_patterns(names: str, n_frames: int, seed: int) -> dict[str, list[np.ndarray]]:
    """Patterns of each named part over n_frames frames, labelled by the nearest true
    position (what a teacher pointing at the parts would give)."""
    rng = np.random.default_rng(seed)
    out: dict[str, list[np.ndarray]] = {n: [] for n in names}
    for _ in range(n_frames):
        img, where = frame(names, rng)
        blobs = perceive(img, normalize_rotation=True).blobs
        assert len(blobs) == len(names)
        for b in blobs:
            name = min(where, key=lambda n: math.hypot(b.kx - where[n][0], b.ky - where[n][1]))
            out[name].append(np.asarray(b.pattern))
    return out


@pytest.fixture(scope="module")
def views() -> dict[str, dict[str, list[np.ndarray]]]:
    return {"teach": seen_patterns("AB", 19, seed=1), "test": seen_patterns("ABC", 40, seed=2)}


@pytest.fixture(scope="module")
def taught(views) -> PartIdentifier:
    ident = PartIdentifier(vigilance=0.8)
    ident.teach("A", views["teach"]["A"]).teach("B", views["teach"]["B"])
    return ident


def test_parts_told_apart_at_any_pose_and_the_unknown_rejected(views, taught) -> None:
    for name in "ABC":
        ids = taught.identify_many(np.array(views["test"][name]))
        want = None if name == "C" else name
        assert [i.name for i in ids] == [want] * 40, name
        if want is None:
            assert all(i.category == -1 for i in ids)
            assert max(i.similarity for i in ids) < 0.65  # far below vigilance 0.8
        else:
            assert min(i.similarity for i in ids) >= 0.8
            assert all(i.iterations >= 1 for i in ids)
    # canonical rotation keeps the symmetric frame B in one category (no erosion per angle)
    assert taught.nets["B"].n_categories_ <= 2
    assert taught.nets["A"].n_categories_ <= 2


def test_sensor_noise_at_the_papers_vigilance_and_a_lower_one(views) -> None:
    rng = np.random.default_rng(4)
    teach = np.array(views["teach"]["A"])
    noisy = teach ^ (rng.random(teach.shape) < 0.005)  # 0.5 % of the pixels flipped
    strict = PartIdentifier(vigilance=1.0).teach("A", teach)
    loose = PartIdentifier(vigilance=0.8).teach("A", teach)
    # at rho = 1.0 the taught views themselves still resonate (similarity 1)...
    assert [i.name for i in strict.identify_many(teach)] == ["A"] * len(teach)
    # ...but a few flipped pixels put an input bit outside every template: unknown
    strict_noisy = [i.name for i in strict.identify_many(noisy)]
    assert strict_noisy.count("A") <= 2
    # and so is the same part at a new pose
    assert [i.name for i in strict.identify_many(views["test"]["A"][:10])].count("A") <= 2
    # at rho = 0.8 noise and new poses are absorbed
    assert [i.name for i in loose.identify_many(noisy)] == ["A"] * len(teach)
    heavy = teach ^ (rng.random(teach.shape) < 0.02)
    assert [i.name for i in loose.identify_many(heavy)] == ["A"] * len(teach)
    assert [i.name for i in loose.identify_many(views["test"]["A"])] == ["A"] * 40


def test_small_blob_inside_a_template_is_rejected_by_coverage(taught) -> None:
    screw = np.zeros((80, 80), bool)
    yy, xx = np.mgrid[:80, :80]
    screw[(xx - 39.5) ** 2 + (yy - 39.5) ** 2 <= 4.5**2] = True  # a disc inside A's handle
    paper_rule = PartIdentifier(vigilance=0.8, min_coverage=0.0)
    paper_rule.nets = taught.nets
    assert paper_rule.identify(screw).name == "A"  # similarity 1: inside the template
    r = taught.identify(screw)
    assert r.name is None and r.similarity == pytest.approx(1.0)


def test_claims_ordered_by_similarity_then_name() -> None:
    p = np.zeros((8, 8), bool)
    p[2:6, 1:7] = True
    ident = PartIdentifier(vigilance=0.5, canonicalize=False)
    ident.teach("Y", p).teach("X", p)
    assert ident.identify(p) == Identification("X", 0, 1.0, 1, 1.0)
    q = p.copy()
    q[6, 1:7] = True  # similarity 24/30 with both
    ident.teach("Z", q)  # similarity 30/30 with Z
    assert ident.identify(q).name == "Z"


def test_canonical_pattern_turns_symmetric_parts_to_one_angle(views) -> None:
    B = [canonical_pattern(p) for p in views["test"]["B"][:10]]
    ref = B[0]
    for b in B[1:]:
        assert (b & ref).sum() / b.sum() > 0.85
    raw = views["test"]["B"][:10]
    assert min((b & raw[0]).sum() / b.sum() for b in raw[1:]) < 0.85  # without it
    a = views["test"]["A"][0]
    np.testing.assert_array_equal(canonical_pattern(a), a)  # A has an axis: unchanged
    with pytest.raises(ValueError, match="2-D"):
        canonical_pattern(np.zeros(5, bool))


def test_save_load_round_trip_and_bad_input(tmp_path, views, taught) -> None:
    path = tmp_path / "parts.npz"
    taught.save(path)
    back = PartIdentifier.load(path)
    assert back.names == ("A", "B") and back.vigilance == 0.8
    test = views["test"]["A"][:5] + views["test"]["B"][:5] + views["test"]["C"][:5]
    assert back.identify_many(np.array(test)) == taught.identify_many(np.array(test))
    with pytest.raises(ModelFileError):
        PartIdentifier.load(tmp_path / "missing.npz")
    taught.nets["A"].save(tmp_path / "net.npz")
    with pytest.raises(ModelFileError, match="part-identifier"):
        PartIdentifier.load(tmp_path / "net.npz")
    with pytest.raises(RuntimeError, match="teach it first"):
        PartIdentifier().identify(test[0])
    with pytest.raises(ValueError, match="name"):
        PartIdentifier().teach("", test[0])
    with pytest.raises(ValueError, match="pixels"):
        back.teach("A", np.ones((10, 10), bool))
    with pytest.raises(ValueError, match="all zero"):
        back.teach("A", np.zeros((80, 80), bool))
    with pytest.raises(ValueError, match="binary"):
        back.identify(np.full((80, 80), 2))
    as_int = np.array(views["test"]["B"][0], dtype=np.uint8)  # 0/1 ints work like bools
    assert back.identify(as_int) == back.identify(views["test"]["B"][0])
    with pytest.raises(ValueError, match="min_coverage"):
        PartIdentifier(min_coverage=1.5)
