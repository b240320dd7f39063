"""The identifier's looser recognition threshold (accept) and the square-frame canonical
rotation under small perspective distortions."""

import numpy as np
import pytest

from empirobot.nets.part_identifier import PartIdentifier, canonical_pattern


def frame_pattern(outer: int = 50, hole: int = 36, skew: float = 0.0) -> np.ndarray:
    """A square frame in an 80 x 80 pattern; ``skew`` stretches it a little (perspective)."""
    P = np.zeros((80, 80), bool)
    y, x = np.mgrid[0:80, 0:80] - 39.5
    x = x * (1 + skew)
    P[(np.abs(x) <= outer / 2) & (np.abs(y) <= outer / 2)] = True
    P[(np.abs(x) < hole / 2) & (np.abs(y) < hole / 2)] = False
    return P


def bar_pattern(length: int, width: int) -> np.ndarray:
    P = np.zeros((80, 80), bool)
    P[40 - width // 2 : 40 + width // 2, 40 - length // 2 : 40 + length // 2] = True
    return P


def test_slightly_stretched_square_is_still_canonicalised() -> None:
    plain = canonical_pattern(frame_pattern())
    stretched = canonical_pattern(frame_pattern(skew=0.06))
    # both turned the same way: most of their pixels agree
    assert (plain & stretched).sum() / plain.sum() > 0.85


def test_accept_recognises_a_view_just_below_vigilance() -> None:
    taught = bar_pattern(60, 14)
    strict = PartIdentifier(vigilance=0.9).teach("A", taught)
    loose = PartIdentifier(vigilance=0.9, accept=0.7).teach("A", taught)
    view = bar_pattern(60, 16)  # 14/16 = 0.875 of its pixels are in the template
    assert strict.identify(view).name is None
    ident = loose.identify(view)
    assert ident.name == "A" and ident.similarity == pytest.approx(14 / 16)
    unknown = bar_pattern(20, 40)
    assert loose.identify(unknown).name is None


def test_accept_must_not_exceed_vigilance(tmp_path) -> None:
    with pytest.raises(ValueError, match="accept"):
        PartIdentifier(vigilance=0.8, accept=0.9)
    ident = PartIdentifier(vigilance=0.8, accept=0.6).teach("A", bar_pattern(60, 14))
    ident.save(tmp_path / "p.npz")
    assert PartIdentifier.load(tmp_path / "p.npz").accept == 0.6
