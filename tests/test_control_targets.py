"""Image targets learned from taught examples."""

import numpy as np
import pytest

from empirobot.control.targets import ImageTargets
from empirobot.errors import EmpirobotError


def synthetic(n: int, seed: int):
    """Marker = centroid + the grasp offset (9 px, 2 px) turned by the heading, plus a 1 %
    parallax about the image centre; B's target = its centroid plus 0.8 % parallax."""
    rng = np.random.default_rng(seed)
    kx, ky = rng.uniform(80, 560, n), rng.uniform(60, 420, n)
    h = rng.uniform(-180, 180, n)
    r = np.deg2rad(h)
    o = np.array([9.0, 2.0])
    mu = kx + o[0] * np.cos(r) - o[1] * np.sin(r) + 0.01 * (kx - 320)
    mv = ky + o[0] * np.sin(r) + o[1] * np.cos(r) + 0.01 * (ky - 240)
    bx, by = rng.uniform(80, 560, n), rng.uniform(60, 420, n)
    pu, pv = bx + 0.008 * (bx - 320), by + 0.008 * (by - 240)
    return (
        np.column_stack([kx, ky, h]),
        np.column_stack([mu, mv]),
        np.column_stack([bx, by]),
        np.column_stack([pu, pv]),
    )


def test_recovers_grasp_and_place_targets() -> None:
    ga, gm, pb, pm = synthetic(19, 0)
    t = ImageTargets().fit(ga, gm, pb, pm)
    ga2, gm2, pb2, pm2 = synthetic(50, 1)
    for x, m in zip(ga2, gm2, strict=True):
        assert np.hypot(*(t.grasp_px(*x) - m)) < 1e-2
    for x, m in zip(pb2, pm2, strict=True):
        assert np.hypot(*(t.place_px(*x) - m)) < 1e-2


def test_needs_examples_and_fit() -> None:
    ga, gm, pb, pm = synthetic(2, 0)
    with pytest.raises(EmpirobotError, match="at least 3"):
        ImageTargets().fit(ga, gm, pb, pm)
    with pytest.raises(EmpirobotError, match="not fitted"):
        ImageTargets().grasp_px(1.0, 2.0, 3.0)
    ga, gm, pb, pm = synthetic(5, 0)
    gm[0, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        ImageTargets().fit(ga, gm, pb, pm)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        ImageTargets().fit(ga[:, :2], gm, pb, pm)
