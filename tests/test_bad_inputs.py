"""The bad-input corpus: every command of identify, art1, bpnet and sim (and the experience
store under learn and report) with missing, empty, wrong-type, huge, NaN and negative
inputs, damaged files and outputs aimed at inputs, through the real CLI.

Each case must end with a non-zero exit and one clear message naming what was wrong (the
``expect`` text), never a traceback, and leave every input file byte for byte as it was.
The cases that must succeed check the file they write (a .jpg holds JPEG bytes).
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import re
import zipfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from empirobot.cli import app

runner = CliRunner()


# ----------------------------------------------------------------------------- inputs


def _npz(path: Path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def _header(obj: object) -> bytes:
    return _npy(np.frombuffer(json.dumps(obj).encode(), dtype=np.uint8))


def _tamper(src: Path, dst: Path, edit) -> None:
    """Copy an empirobot model, changing its arrays and header with ``edit`` and keeping the
    checksum right (so only the change itself can be refused)."""
    from empirobot.modelfile import HEADER_KEY, _checksum

    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k != HEADER_KEY}
        header = json.loads(z[HEADER_KEY].tobytes())
    arrays, header = edit(arrays, header)
    header["checksum"] = _checksum(arrays)
    members = {f"{k}.npy": _npy(v) for k, v in arrays.items()}
    members[f"{HEADER_KEY}.npy"] = _header(header)
    _npz(dst, members)


def _lying_npz(path: Path) -> None:
    """A 1 kB npz whose array header claims 10**12 float64 values (8 TB)."""
    head = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        head, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    header = {
        "format": "empirobot-model",
        "kind": "bpnet",
        "version": 1,
        "params": {},
        "checksum": "0",
    }
    _npz(
        path,
        {
            "theta.npy": b"\x93NUMPY" + head.getvalue()[6:] + b"\0" * 64,
            "__header__.npy": _header(header),
        },
    )


def _toml(base: str, old: str, new: str) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from empirobot.config import CellConfig, cell_config_to_toml
    from empirobot.datasets import paper_rows
    from empirobot.sim.cell import SimCell

    d = tmp_path_factory.mktemp("inputs")
    p: dict[str, Path] = {"dir": d / "a-folder", "missing": d / "missing.png"}
    p["dir"].mkdir()
    cell = SimCell(CellConfig(), seed=0)
    frame = cell.camera.capture()
    p["frame"] = d / "frame.png"
    cv2.imwrite(str(p["frame"]), frame)
    p["black"] = d / "black.png"
    cv2.imwrite(str(p["black"]), np.zeros((120, 160, 3), np.uint8))
    p["empty"] = d / "empty.png"
    p["empty"].write_bytes(b"")
    p["random"] = d / "random.png"
    p["random"].write_bytes(np.random.default_rng(0).bytes(3000))
    # a PNG whose header says 100000 x 100000 pixels
    _ok, png = cv2.imencode(".png", np.zeros((4, 4), np.uint8))
    big = bytearray(png.tobytes())
    big[16:24] = (100000).to_bytes(4, "big") * 2
    import zlib

    big[29:33] = zlib.crc32(bytes(big[12:29])).to_bytes(4, "big")
    p["huge_png"] = d / "huge.png"
    p["huge_png"].write_bytes(bytes(big))

    rows = paper_rows().A
    p["csv"] = d / "taught.csv"
    with p["csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["kx", "ky", "theta_deg", "th1", "th2", "th3", "th4"])
        for x, y in zip(rows.features, rows.desired, strict=True):
            w.writerow([*x, *y])
    text = p["csv"].read_text().splitlines()
    for name, value in (("csv_1e308", "1e308"), ("csv_nan", "nan"), ("csv_word", "abc")):
        p[name] = d / f"{name}.csv"
        cells = text[2].split(",")
        cells[1] = value
        p[name].write_text("\n".join([*text[:2], ",".join(cells), *text[3:]]) + "\n")
    p["csv_empty"] = d / "empty.csv"
    p["csv_empty"].write_text("")
    p["csv_binary"] = d / "binary.csv"
    p["csv_binary"].write_bytes(b"\xff\xfe\x00\x81" * 200)

    r = runner.invoke(
        app, ["bpnet", "train", str(p["csv"]), "--epochs", "50", "--model", str(d / "a.npz")]
    )
    assert r.exit_code == 0, r.output
    p["model"] = d / "a.npz"
    r = runner.invoke(app, ["art1", "train", str(p["frame"]), "--model", str(d / "parts.npz")])
    assert r.exit_code == 0, r.output
    p["art1"] = d / "parts.npz"

    p["m_random"] = d / "m_random.npz"
    p["m_random"].write_bytes(np.random.default_rng(1).bytes(5000))
    p["m_npy"] = d / "m_raw.npz"
    p["m_npy"].write_bytes(_npy(np.zeros(10)))
    p["m_list_header"] = d / "m_list.npz"
    _tamper(p["model"], p["m_list_header"], lambda a, h: (a, h))
    with np.load(p["m_list_header"]) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["__header__"] = np.frombuffer(b"[1, 2, 3]", dtype=np.uint8)
    np.savez(p["m_list_header"], **arrays)
    p["m_no_params"] = d / "m_no_params.npz"
    _tamper(
        p["model"],
        p["m_no_params"],
        lambda a, h: (a, {k: v for k, v in h.items() if k != "params"}),
    )
    p["m_nan"] = d / "m_nan.npz"

    def nan_theta(a, h):
        a = dict(a)
        a["theta"] = np.full_like(a["theta"], np.nan)
        return a, h

    _tamper(p["model"], p["m_nan"], nan_theta)
    p["art1_nan"] = d / "art1_nan.npz"

    def nan_templates(a, h):
        a = dict(a)
        a["templates"] = np.full(a["templates"].shape, np.nan)
        return a, h

    _tamper(p["art1"], p["art1_nan"], nan_templates)
    p["m_lying"] = d / "m_lying.npz"
    _lying_npz(p["m_lying"])

    good = cell_config_to_toml(CellConfig())
    tomls = {
        "toml_channel": _toml(good, "channel = 0", "channel = 99"),
        "toml_us": _toml(good, "us_per_deg = 11.11111111111111", "us_per_deg = 1000.0"),
        "toml_camera": _toml(good, "width_px = 640", "width_px = 100000"),
        "toml_nan": _toml(good, "focal_px = 1150.0", "focal_px = nan"),
        "toml_bad": "[arm\nbase_mm = 1",
    }
    for name, body in tomls.items():
        p[name] = d / f"{name}.toml"
        p[name].write_text(body)
    p["toml_binary"] = d / "binary.toml"
    p["toml_binary"].write_bytes(b"\x00\x01\x02\xff" * 100)
    p["toml_dir"] = d / "cell-folder.toml"
    p["toml_dir"].mkdir()

    p["data_junk"] = d / "data-junk"
    p["data_junk"].mkdir()
    (p["data_junk"] / "experience.sqlite3").write_bytes(b"this is not sqlite" * 200)
    p["data_collided"] = d / "data-collided"  # two runs' entries over each other
    _collided(p["data_collided"])
    p["out"] = tmp_path_factory.mktemp("outputs")
    return p


def _collided(folder: Path) -> None:
    import sqlite3

    from empirobot.control.empirical import ReliabilityMemory
    from empirobot.store import ExperienceStore

    folder.mkdir()
    m = ReliabilityMemory(scales={"A": np.ones(3), "B": np.ones(2)})
    with ExperienceStore(folder / "experience.sqlite3") as st:
        for k in range(4):
            part = "AB"[k % 2]
            i = m.add(part, np.ones(3 if part == "A" else 2) * k, np.ones(4), "servo")
            st.record_episode({"mode": "autonomous", "success": True}, m, [i])
    con = sqlite3.connect(folder / "experience.sqlite3")
    con.execute("UPDATE outputs SET features='[1.0, 2.0, 3.0]' WHERE idx=1")  # B given A's
    con.commit()
    con.close()


def _hashes(folder: Path) -> dict[str, str]:
    return {
        str(f.relative_to(folder)): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(folder.rglob("*"))
        if f.is_file() and not f.name.endswith(("-wal", "-shm", ".lock"))
    }


# ----------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    args: tuple[str, ...]  # {name} is replaced by the input's path, {out} by the outputs dir
    expect: str  # text the message must hold (case-insensitive)
    code: int | None = None  # the exit code, when it matters (2: a usage error)


def C(args: str, expect: str, code: int | None = None) -> Case:
    return Case(tuple(args.split()), expect, code)


CASES: dict[str, Case] = {
    # identify
    "identify missing": C("identify {missing}", "no such file"),
    "identify empty": C("identify {empty}", "empty file"),
    "identify folder": C("identify {dir}", "not a file"),
    "identify random bytes": C("identify {random}", "not an image"),
    "identify huge header": C("identify {huge_png}", "above the limit"),
    "identify threshold 999": C("identify {frame} -t 999", "0..256", 2),
    "identify threshold nan": C("identify {frame} -t nan", "integer", 2),
    "identify threshold -1": C("identify {frame} -t -1", "0..256", 2),
    "identify min-area 0": C("identify {frame} --min-area 0", "min-area", 2),
    "identify save over input": C("identify {frame} --save-binary {frame}", "is the input"),
    "identify save to folder": C("identify {frame} --save-binary {dir}", "is a folder"),
    "identify save from root": C(
        "identify {frame} --save-binary {out}/nonexistent/x/y.png", "no such folder"
    ),
    "identify save .gif": C("identify {frame} --save-binary {out}/b.gif", "extension '.gif'"),
    "identify save no suffix": C("identify {frame} --save-binary {out}/b", "no extension"),
    # art1
    "art1 train threshold 999": C("art1 train {frame} -t 999 --model {out}/m.npz", "256", 2),
    "art1 train initial 1e9": C(
        "art1 train {frame} --initial 1000000000 --model {out}/m.npz", "1000", 2
    ),
    "art1 train initial -1": C(
        "art1 train {frame} --initial -1 --model {out}/m.npz", "greater than or equal to 1", 2
    ),
    "art1 train max-categories huge": C(
        "art1 train {frame} --max-categories 999999999 --model {out}/m.npz", "1000", 2
    ),
    "art1 train epochs 0": C("art1 train {frame} --epochs 0 --model {out}/m.npz", "epochs", 2),
    "art1 train epochs 1e12": C(
        "art1 train {frame} --epochs 1000000000000 --model {out}/m.npz", "10000", 2
    ),
    "art1 train vigilance nan": C(
        "art1 train {frame} --vigilance nan --model {out}/m.npz", "finite", 2
    ),
    "art1 train L inf": C("art1 train {frame} --L inf --model {out}/m.npz", "finite", 2),
    "art1 train L 0.5": C("art1 train {frame} --L 0.5 --model {out}/m.npz", "> 1", 2),
    "art1 train black frame": C("art1 train {black} --model {out}/m.npz", "every pixel"),
    "art1 train model over input": C("art1 train {frame} --model {frame}", "extension"),
    "art1 train model over input npz": C(
        "art1 train {frame} {art1} --model {art1}", "is the input"
    ),
    "art1 train model folder": C("art1 train {frame} --model {dir}", "is a folder"),
    "art1 train missing image": C("art1 train {missing} --model {out}/m.npz", "no such file"),
    "art1 classify no model": C("art1 classify {frame} --model {missing}", "no such model"),
    "art1 classify random model": C("art1 classify {frame} --model {m_random}", "not an .npz"),
    "art1 classify raw npy": C("art1 classify {frame} --model {m_npy}", ".npy"),
    "art1 classify folder model": C("art1 classify {frame} --model {dir}", "is a folder"),
    "art1 classify nan templates": C("art1 classify {frame} --model {art1_nan}", "nan"),
    "art1 classify bpnet model": C("art1 classify {frame} --model {model}", "expected 'art1'"),
    "art1 classify threshold 999": C("art1 classify {frame} -t 999 --model {art1}", "256", 2),
    "art1 show over model": C("art1 show --model {art1} --out {art1}", "extension"),
    "art1 show to folder": C("art1 show --model {art1} --out {dir}", "is a folder"),
    "art1 show from root": C("art1 show --model {art1} --out {out}/nonexistent/x/t.png", "no such"),
    "art1 show lying model": C("art1 show --model {m_lying} --out {out}/t.png", "bytes"),
    "art1 show columns 0": C(
        "art1 show --model {art1} --columns 0 --out {out}/t.png", "greater than or equal to 1", 2
    ),
    # bpnet train
    "bpnet train missing": C("bpnet train {missing}", "no such file"),
    "bpnet train empty": C("bpnet train {csv_empty}", "empty"),
    "bpnet train folder": C("bpnet train {dir}", "is a folder"),
    "bpnet train binary": C("bpnet train {csv_binary}", "not a text file"),
    "bpnet train 1e308": C("bpnet train {csv_1e308}", "outside"),
    "bpnet train nan cell": C("bpnet train {csv_nan}", "not finite"),
    "bpnet train word cell": C("bpnet train {csv_word}", "not a number"),
    "bpnet train epochs 0": C("bpnet train {csv} --epochs 0", "epochs", 2),
    "bpnet train epochs -1": C("bpnet train {csv} --epochs -1", "epochs", 2),
    "bpnet train epochs 1e12": C("bpnet train {csv} --epochs 1000000000000", "1000000", 2),
    "bpnet train huge layer": C("bpnet train {csv} --layers 3,100000,4", "limit of 1,000"),
    "bpnet train many layers": C(
        "bpnet train {csv} --layers 3,2,2,2,2,2,2,2,2,2,2,2,2,2,4", "2..12"
    ),
    "bpnet train layer -1": C("bpnet train {csv} --layers 3,-1,4", "positive"),
    "bpnet train layer word": C("bpnet train {csv} --layers 3,x,4", "sizes like"),
    "bpnet train lm too big": C(
        "bpnet train {csv} --optimizer lm --layers 3,1000,1000,4", "jacobian"
    ),
    "bpnet train lr nan": C("bpnet train {csv} --lr nan", "finite", 2),
    "bpnet train lr -1": C("bpnet train {csv} --lr -1", "> 0", 2),
    "bpnet train momentum 2": C("bpnet train {csv} --momentum 2", "<= 1", 2),
    "bpnet train alpha inf": C("bpnet train {csv} --alpha inf", "finite", 2),
    "bpnet train seed -3": C("bpnet train {csv} --seed -3", "greater than or equal to 0", 2),
    "bpnet train batch -4": C("bpnet train {csv} --batch -4", "batch"),
    "bpnet train batch word": C("bpnet train {csv} --batch abc", "batch"),
    "bpnet train model over csv": C("bpnet train {csv} --model {csv}", "extension"),
    "bpnet train model folder": C("bpnet train {csv} --model {dir}", "is a folder"),
    "bpnet train plot .jpg": C("bpnet train {csv} --plot {out}/c.jpg", "extension"),
    "bpnet train plot from root": C(
        "bpnet train {csv} --plot {out}/nonexistent/x/c.png", "no such"
    ),
    "bpnet train no column": C("bpnet train {csv} --inputs kx,nope", "no column"),
    # bpnet predict
    "bpnet predict out over csv": C("bpnet predict {csv} --model {model} --out {csv}", "input"),
    "bpnet predict out over model": C(
        "bpnet predict {csv} --model {model} --out {model}", "extension"
    ),
    "bpnet predict out folder": C("bpnet predict {csv} --model {model} --out {dir}", "folder"),
    "bpnet predict out from root": C(
        "bpnet predict {csv} --model {model} --out {out}/nonexistent/x/p.csv", "no such folder"
    ),
    "bpnet predict random model": C("bpnet predict {csv} --model {m_random}", "not an .npz"),
    "bpnet predict raw npy": C("bpnet predict {csv} --model {m_npy}", "single numpy array"),
    "bpnet predict list header": C("bpnet predict {csv} --model {m_list_header}", "header"),
    "bpnet predict no params": C("bpnet predict {csv} --model {m_no_params}", "params"),
    "bpnet predict nan weights": C("bpnet predict {csv} --model {m_nan}", "nan"),
    "bpnet predict lying model": C("bpnet predict {csv} --model {m_lying}", "claims"),
    "bpnet predict art1 model": C("bpnet predict {csv} --model {art1}", "expected 'bpnet'"),
    "bpnet predict folder model": C("bpnet predict {csv} --model {dir}", "is a folder"),
    "bpnet predict 1e308": C("bpnet predict {csv_1e308} --model {model}", "outside"),
    # bpnet paper
    "bpnet paper epochs 0": C("bpnet paper --epochs 0", "epochs", 2),
    "bpnet paper epochs 1e12": C("bpnet paper --epochs 1000000000000", "1000000", 2),
    "bpnet paper seed -3": C("bpnet paper --seed -3", "greater than or equal to 0", 2),
    "bpnet paper part C": C("bpnet paper --part C", "A or B"),
    "bpnet paper lr inf": C("bpnet paper --lr inf", "finite", 2),
    "bpnet paper model folder": C("bpnet paper --model {dir}", "is a folder"),
    # sim snapshot
    "sim snapshot seed -3": C(
        "sim snapshot --seed -3 --out {out}/s.png", "greater than or equal to 0", 2
    ),
    "sim snapshot out folder": C("sim snapshot --out {dir}", "is a folder"),
    "sim snapshot out from root": C(
        "sim snapshot --out {out}/nonexistent/x/s.png", "no such folder"
    ),
    "sim snapshot out .gif": C("sim snapshot --out {out}/s.gif", "extension"),
    "sim snapshot out over config": C(
        "sim snapshot --config {toml_bad} --out {toml_bad}", "extension"
    ),
    "sim snapshot pose": C("sim snapshot --pose up --out {out}/s.png", "home, grasp or place"),
    "sim snapshot config channel 99": C(
        "sim snapshot --config {toml_channel} --out {out}/s.png", "0..31"
    ),
    "sim snapshot config us_per_deg": C(
        "sim snapshot --config {toml_us} --out {out}/s.png", "us_per_deg"
    ),
    "sim snapshot config camera": C(
        "sim snapshot --config {toml_camera} --out {out}/s.png", "16..8192"
    ),
    "sim snapshot config nan": C("sim snapshot --config {toml_nan} --out {out}/s.png", "finite"),
    "sim snapshot config bad toml": C(
        "sim snapshot --config {toml_bad} --out {out}/s.png", "not valid toml"
    ),
    "sim snapshot config binary": C(
        "sim snapshot --config {toml_binary} --out {out}/s.png", "not a text file"
    ),
    "sim snapshot config folder": C(
        "sim snapshot --config {toml_dir} --out {out}/s.png", "is a folder"
    ),
    "sim snapshot config missing": C(
        "sim snapshot --config {missing} --out {out}/s.png", "no such file"
    ),
    "sim snapshot config empty": C(
        "sim snapshot --config {empty} --out {out}/s.png", "missing section"
    ),
    # sim teach
    "sim teach poses 1e12": C("sim teach --poses 1000000000000 --out {out}/t.csv", "10000", 2),
    "sim teach poses 0": C(
        "sim teach --poses 0 --out {out}/t.csv", "greater than or equal to 1", 2
    ),
    "sim teach poses -1": C(
        "sim teach --poses -1 --out {out}/t.csv", "greater than or equal to 1", 2
    ),
    "sim teach seed -3": C(
        "sim teach --seed -3 --out {out}/t.csv", "greater than or equal to 0", 2
    ),
    "sim teach profile": C("sim teach --profile easy --out {out}/t.csv", "--profile", 2),
    "demo profile": C("demo --profile easy --out {out}/d", "--profile", 2),
    "learn taught-csv missing": C(
        "learn --data {out}/d --taught-csv {out}/nothing.csv", "no such file", 1
    ),
    "sim teach out folder": C("sim teach --poses 1 --out {dir}", "is a folder"),
    "sim teach out over csv input": C("sim teach --config {csv} --out {csv}", "input"),
    "sim teach config channel 99": C(
        "sim teach --config {toml_channel} --out {out}/t.csv", "0..31"
    ),
    "sim teach config binary": C(
        "sim teach --config {toml_binary} --out {out}/t.csv", "not a text file"
    ),
    # sim config
    "sim config out folder": C("sim config --out {dir}", "is a folder"),
    "sim config out from root": C("sim config --out {out}/nonexistent/x/c.toml", "no such folder"),
    "sim config out .txt": C("sim config --out {out}/c.txt", "extension"),
    "sim config preset": C("sim config --preset nope --out {out}/c.toml", "preset"),
    # the experience store under learn and report
    "learn damaged database": C("learn --episodes 1 --data {data_junk}", "empirobot doctor"),
    "report damaged database": C("report --data {data_junk} --out {out}/r.html", "doctor"),
    "report collided database": C(
        "report --data {data_collided} --out {out}/r.html", "empirobot doctor"
    ),
    "learn data is a file": C("learn --episodes 1 --data {csv}", "not a folder"),
}


def _run(case: Case, inputs: dict[str, Path]):
    fields = {k: str(v) for k, v in inputs.items()}
    args = [a.format(**fields) for a in case.args]
    return runner.invoke(app, args)


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input(name: str, inputs: dict[str, Path]) -> None:
    case = CASES[name]
    folder = inputs["frame"].parent
    before = _hashes(folder)
    r = _run(case, inputs)
    assert r.exception is None or isinstance(r.exception, SystemExit), (
        f"{name}: a traceback ({type(r.exception).__name__}: {r.exception})\n{r.output}"
    )
    assert "Traceback" not in r.output
    assert r.exit_code != 0, f"{name}: accepted\n{r.output}"
    if case.code is not None:
        assert r.exit_code == case.code, r.output
    said = " ".join(re.sub("[│╭╮╰╯─]", " ", r.output).split()).lower()  # unwrap usage panels
    assert case.expect.lower() in said, f"{name}: unclear message\n{r.output}"
    assert _hashes(folder) == before, f"{name}: an input file changed"
    assert not (inputs["out"] / "nonexistent").exists(), f"{name}: created folders"


def test_error_lines_are_single(inputs: dict[str, Path]) -> None:
    """A user error (exit 1) is one line on stderr."""
    for name in ("bpnet predict out over csv", "sim snapshot config channel 99"):
        r = _run(CASES[name], inputs)
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        assert r.exit_code == 1 and len(lines) == 1, r.output


def test_black_frame_message_says_what_happened(inputs: dict[str, Path]) -> None:
    r = runner.invoke(app, ["identify", str(inputs["black"])])
    assert r.exit_code == 0
    assert "every pixel is darker than the threshold" in r.output
    assert "nothing darker" not in r.output


@pytest.mark.parametrize("suffix", [".png", ".jpg", ".jpeg", ".bmp"])
def test_outputs_hold_the_format_their_name_says(suffix: str, inputs: dict[str, Path]) -> None:
    magic = {".png": b"\x89PNG", ".jpg": b"\xff\xd8", ".jpeg": b"\xff\xd8", ".bmp": b"BM"}
    out = inputs["out"] / f"fig{suffix}"
    r = runner.invoke(app, ["identify", str(inputs["frame"]), "--save-binary", str(out)])
    assert r.exit_code == 0, r.output
    assert out.read_bytes().startswith(magic[suffix])
    snap = inputs["out"] / f"new-folder/snap{suffix}"  # one missing last folder is created
    r = runner.invoke(app, ["sim", "snapshot", "--out", str(snap)])
    assert r.exit_code == 0, r.output
    assert snap.read_bytes().startswith(magic[suffix])
    assert not [p for p in snap.parent.iterdir() if p.name.startswith(".")]  # no temp left


def test_predict_writes_beside_its_inputs(inputs: dict[str, Path]) -> None:
    out = inputs["out"] / "p.csv"
    r = runner.invoke(
        app,
        [
            "bpnet",
            "predict",
            str(inputs["csv"]),
            "--model",
            str(inputs["model"]),
            "--out",
            str(out),
        ],
    )
    assert r.exit_code == 0, r.output
    assert out.read_text().startswith("kx,ky,theta_deg,th1")


# ----------------------------------------------------------------------------- fuzz


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.binary(max_size=600))
def test_any_bytes_as_a_model_is_refused_clearly(tmp_path: Path, data: bytes) -> None:
    from empirobot.errors import ModelFileError
    from empirobot.modelfile import load_model

    path = tmp_path / "fuzz.npz"
    path.write_bytes(data)
    with pytest.raises(ModelFileError) as info:
        load_model(path, "bpnet", 1)
    assert "allow_pickle" not in str(info.value)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(text=st.text(max_size=300))
def test_any_text_as_a_csv_gives_data_or_one_clear_error(tmp_path: Path, text: str) -> None:
    from empirobot.errors import EmpirobotError
    from empirobot.nets.columns import read_csv_columns

    path = tmp_path / "fuzz.csv"
    path.write_text(text, encoding="utf-8")
    try:
        out = read_csv_columns(path, ["a", "b"])
    except EmpirobotError as exc:
        assert str(path) in str(exc)
        return
    assert np.isfinite(out).all() and np.abs(out).max(initial=0) <= 1e9


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.one_of(st.binary(max_size=400), st.text(max_size=400).map(str.encode)))
def test_any_bytes_as_a_cell_toml_give_one_config_error(tmp_path: Path, data: bytes) -> None:
    from empirobot.config import ConfigError, load_cell_config

    path = tmp_path / "cell.toml"
    path.write_bytes(data)
    with pytest.raises(ConfigError, match=r"cell\.toml"):
        load_cell_config(path)


_PREFIXES = [b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8", b"BM", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR"]


@settings(
    max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(prefix=st.sampled_from(_PREFIXES), data=st.binary(max_size=400))
def test_any_bytes_as_an_image_give_one_image_error(
    tmp_path: Path, prefix: bytes, data: bytes
) -> None:
    from empirobot.vision.errors import ImageError
    from empirobot.vision.image_io import read_image

    path = tmp_path / "fuzz.png"
    path.write_bytes(prefix + data)
    try:
        image = read_image(path)
    except ImageError as exc:
        assert str(path) in str(exc)
        return
    assert image.dtype == np.uint8 and image.ndim == 3
