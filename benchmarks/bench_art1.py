"""empirobot's ART-1 against artlib's ART1 (its C++ backend), side by side in one run.

    .venv/bin/python benchmarks/bench_art1.py [--repeats N] [--no-10k]

Data: (1) 200 random 6400-bit patterns at 25 % density; (2) 20 random prototypes x 10
noisy copies (1 % of the bits flipped). Vigilance 0.9 and 1.0, L = 3. Printed: per-pattern
train time (median of one-pattern partial_fit calls, and a whole 200-pattern pass), predict
time per pattern with one pattern per call (median), category counts, where the two
implementations differ and why, and the issue's targets with PASS/FAIL. Timings are wall
clock on whatever machine runs this; medians of repeated calls.
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

from empirobot.nets.art1 import ART1

M, DENSITY, FLIP = 6400, 0.25, 0.01


def median_us(fn, calls) -> float:
    """Median wall time of fn(arg) over the args in `calls`, microseconds."""
    times = []
    for arg in calls:
        t = time.perf_counter()
        fn(arg)
        times.append(time.perf_counter() - t)
    return float(np.median(times) * 1e6)


def datasets(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    random = rng.random((200, M)) < DENSITY
    protos = rng.random((20, M)) < DENSITY
    copies = np.repeat(protos, 10, axis=0) ^ (rng.random((200, M)) < FLIP)
    copies = copies[rng.permutation(200)]
    return {"random": random, "prototypes": copies}


def load_artlib():
    """artlib's C++ ART1, or None (with the reason) when it is not installed."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from artlib.optimized.backends.cpp.ART1 import ART1 as ArtlibCpp  # noqa: N811
    except ImportError as exc:
        return None, str(exc)
    return ArtlibCpp, ""


def train_ours(X: np.ndarray, rho: float, repeats: int) -> tuple[ART1, float, float]:
    """(net, median us per one-pattern partial_fit call, best ms for a 200-pattern pass)."""
    per_call = []
    for _ in range(repeats):
        net = ART1(vigilance=rho)
        per_call.append(median_us(lambda x, n=net: n.partial_fit(x), X))
    passes = []
    for _ in range(repeats):
        t = time.perf_counter()
        net = ART1(vigilance=rho).partial_fit(X)
        passes.append(time.perf_counter() - t)
    return net, float(np.median(per_call)), min(passes) * 1e3


def train_artlib(cls, X: np.ndarray, rho: float, repeats: int):
    """(model, us per pattern of its C++ fit, best ms for the 200-pattern fit)."""
    Xi = X.astype(np.uint8)
    times = []
    for _ in range(repeats):
        model = cls(rho=rho, L=3.0)
        t = time.perf_counter()
        model.fit(Xi)
        times.append(time.perf_counter() - t)
    return model, min(times) / len(X) * 1e6, min(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-10k", action="store_true", help="skip the 10 000-category model")
    args = ap.parse_args()
    artlib_cls, why = load_artlib()
    if artlib_cls is None:
        print(f"artlib not available ({why}): empirobot only")
    a = np.random.default_rng(0).integers(0, 2**63, 1_000_000, dtype=np.uint64)
    calib = median_us(lambda _: np.bitwise_and(a, a[::-1]), range(20))
    print(f"machine calibration: numpy AND of two 1e6-word uint64 arrays: {calib:.0f} us")
    data = datasets()
    rng = np.random.default_rng(1)
    results = {}

    print(
        f"{'data':<11} {'rho':>4} | {'impl':<9} {'cats':>5} {'train us/pat':>13} "
        f"{'pass 200 ms':>12} {'predict us':>11}"
    )
    for name, X in data.items():
        queries = X[rng.integers(0, len(X), 300)] ^ (rng.random((300, M)) < 0.005)
        for rho in (0.9, 1.0):
            net, tr_us, pass_ms = train_ours(X, rho, args.repeats)
            pr_us = median_us(net.predict_one, queries)
            pr2_us = median_us(lambda q, n=net: n.predict(q), queries)
            results[(name, rho, "empirobot")] = (net, pr_us, pass_ms)
            print(
                f"{name:<11} {rho:>4} | {'empirobot':<9} {net.n_categories_:>5} {tr_us:>13.1f} "
                f"{pass_ms:>12.2f} {pr_us:>11.1f}  (predict(): {pr2_us:.1f})"
            )
            if artlib_cls is not None:
                model, a_tr, a_pass = train_artlib(artlib_cls, X, rho, args.repeats)
                Xq = queries.astype(np.uint8)
                a_pr = median_us(lambda q, m=model: m.predict(q[None]), Xq[:100])
                results[(name, rho, "artlib")] = (model, a_pr, a_pass)
                print(
                    f"{'':<11} {'':>4} | {'artlib':<9} {len(model.W):>5} {a_tr:>13.1f} "
                    f"{a_pass:>12.2f} {a_pr:>11.1f}"
                )

    print("\nWhere they differ, and why:")
    if artlib_cls is not None:
        X = data["prototypes"]
        ours, theirs = results[("prototypes", 0.9, "empirobot")][0], None
        theirs = results[("prototypes", 0.9, "artlib")][0]
        nI = X.sum(axis=1)
        print(
            f"- prototypes at rho 0.9: empirobot {ours.n_categories_} categories, artlib "
            f"{len(theirs.W)}. artlib's ART1.match_criterion is |I AND T| / M (it divides by the "
            f"input length dim_), not |I AND T| / |I| (eq. 8): with |I| about {nI.mean():.0f} of "
            f"{M} bits no match can exceed {nI.max() / M:.3f} < 0.9, so every input resets "
            "every node and commits a new one."
        )
        new = np.random.default_rng(5).random((20, M)) < DENSITY
        a_new = theirs.predict(new.astype(np.uint8))
        print(
            f"- unseen random inputs: empirobot predicts {int((ours.predict(new) == -1).sum())}"
            f"/20 unknown (-1); artlib returns a category for {int((a_new >= 0).sum())}/20 "
            "(its predict takes the best choice node without the vigilance test)."
        )
        Xr = data["random"]
        same = all(
            len(results[("random", r, "artlib")][0].W)
            == results[("random", r, "empirobot")][0].n_categories_
            for r in (0.9, 1.0)
        )
        print(
            f"- random patterns: both give one category per pattern ({Xr.shape[0]}) at 0.9 and "
            f"1.0: {'same' if same else 'DIFFERENT'} counts (random 25 % patterns overlap "
            "about 25 %, far below either vigilance)."
        )
    print(
        "- empirobot's choice ties go to the lowest index from integer counts; its vigilance "
        "test is exact (a * q >= p * |I| for rho = p/q)."
    )

    print("\nTargets:")
    ours200 = results[("random", 0.9, "empirobot")]
    checks = [(f"predict vs 200 categories {ours200[1]:.1f} us <= 30 us", ours200[1] <= 30)]
    pass_ms = ours200[2]
    checks.append((f"train 200 patterns at rho 0.9: {pass_ms:.2f} ms <= 20 ms", pass_ms <= 20))
    if artlib_cls is not None:
        ratio = results[("random", 0.9, "artlib")][1] / ours200[1]
        checks.append(
            (f"predict {ratio:.0f}x faster than artlib (C++) at 200 categories >= 40x", ratio >= 40)
        )
    if not args.no_10k:
        big = np.random.default_rng(7).random((10_000, M)) < DENSITY
        t = time.perf_counter()
        net = ART1(vigilance=0.9).partial_fit(big)
        fit_s = time.perf_counter() - t
        q = big[rng.integers(0, 10_000, 200)] ^ (rng.random((200, M)) < 0.005)
        us = median_us(net.predict_one, q)
        unk = median_us(net.predict_one, np.random.default_rng(8).random((100, M)) < DENSITY)
        checks.append(
            (
                f"predict vs {net.n_categories_} categories {us:.0f} us (unknown inputs "
                f"{unk:.0f} us; building it took {fit_s:.1f} s) <= 500 us",
                us <= 500,
            )
        )
        for rho in (1.0,):
            net1 = ART1(vigilance=rho).partial_fit(big)
            us1 = median_us(net1.predict_one, q)
            checks.append((f"  (same at rho {rho}: {us1:.0f} us)", True))
    for text, ok in checks:
        print(f"  [{'PASS' if ok else 'FAIL'}] {text}")


if __name__ == "__main__":
    main()
