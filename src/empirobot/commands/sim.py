"""`empirobot sim ...`: the simulated cell from the command line.

    empirobot sim snapshot --seed N --out scene.png [--pose home|grasp|place] [--with-c]
    empirobot sim teach --poses 19 --seed N --out taught.csv [--oracle] [--profile P]
    empirobot sim config --out cell.toml [--preset al5d|lynx6]   (a complete cell.toml)

`teach` teaches the learning robot through `empirobot.learning.teaching` and writes the
taught-pose CSV (`empirobot.learning.teaching.TAUGHT_COLUMNS`): scene, A's centroid and
angle, B's centroid (pixels, x right / y down; degrees), the taught grasp and place joints
(degrees, commanded: base, shoulder, elbow, wrist), the marker's pixels at the grasp and
the placement, A's area and whether the camera test of the taught assembly passed.
"""

from __future__ import annotations

from pathlib import Path

from empirobot.commands._common import (
    Profile,
    console,
    count_option,
    option,
    profile_option,
    seed_option,
)

GROUP = "sim"
GROUP_HELP = "The simulated cell: camera snapshots and taught examples."

MAX_POSES = 10_000
_OUT_HELP = " Its folder must exist (a missing last folder is created)."
ConfigOpt = option(Path | None, "--config", help="cell.toml to use.")


def snapshot(
    out: option(
        Path,
        "--out",
        help="Image file to write (.png, .jpg or .bmp: the format follows the name)." + _OUT_HELP,
    ) = Path("scene.png"),
    seed: seed_option("Cell and scene seed, >= 0.") = 0,
    pose: option(str, "--pose", help="Arm pose: home, grasp or place.") = "home",
    with_c: option(bool, "--with-c", help="Add part C (the unknown part).") = False,
    config: ConfigOpt = None,
    cell_engine: option(
        str, "--cell", help="Cell engine: simple or mujoco (the physics cell)."
    ) = "simple",
) -> None:
    """Write one camera frame of a simulated scene as an image."""
    from empirobot.config import cell_config
    from empirobot.modelfile import check_output_path
    from empirobot.sim.engines import snapshot as frame_of
    from empirobot.vision.image_io import IMAGE_SUFFIXES, write_image

    check_output_path(out, suffixes=IMAGE_SUFFIXES, inputs=(config,), option="--out")
    frame = frame_of(cell_config(config), seed, engine=cell_engine, pose=pose, with_c=with_c)
    write_image(out, frame)
    console().print(f"wrote {out} (seed {seed}, arm {pose})")


def config_cmd(
    out: option(Path, "--out", help="cell.toml to write (.toml)." + _OUT_HELP) = Path("cell.toml"),
    preset: option(str, "--preset", help="Arm: al5d or lynx6.") = "al5d",
    force: option(bool, "--force", help="Overwrite an existing file.") = False,
) -> None:
    """Write the default cell configuration as a complete cell.toml to edit."""
    from empirobot.config import ArmGeometry, CellConfig, save_cell_config
    from empirobot.errors import EmpirobotError
    from empirobot.modelfile import check_output_path

    presets = {"al5d": ArmGeometry.al5d, "lynx6": ArmGeometry.lynx6}
    if preset not in presets:
        raise EmpirobotError(f"--preset must be one of {sorted(presets)}, got {preset!r}")
    check_output_path(out, suffixes=(".toml",), option="--out")
    if out.exists() and not force:
        raise EmpirobotError(f"{out} exists (pass --force to overwrite)")
    save_cell_config(out, CellConfig(arm=presets[preset]()))
    console().print(f"wrote {out} ({preset})")


def teach(
    out: option(Path, "--out", help="CSV file to write (.csv)." + _OUT_HELP) = Path("taught.csv"),
    poses: count_option("--poses", "Number of taught poses", max=MAX_POSES) = 19,
    seed: seed_option("Cell seed, >= 0 (the scenes: spread over the work space).") = 0,
    oracle: option(bool, "--oracle", help="A perfect teacher instead of a person.") = False,
    profile: profile_option("hobby (default) or benign; --config wins.") = Profile.hobby,
    config: ConfigOpt = None,
) -> None:
    """Write taught examples: the features the robot saw, the teacher's joints, where the
    gripper's marker was, and the robot's camera test of each taught assembly (the taught
    pose CSV that `learn --taught-csv` and `bpnet train` read)."""
    from empirobot.config import cell_config
    from empirobot.learning.folder import teach_on_sim
    from empirobot.learning.teaching import write_taught_csv
    from empirobot.modelfile import check_output_path

    check_output_path(out, suffixes=(".csv",), inputs=(config,), option="--out")
    cfg = cell_config(config, profile)
    taught = teach_on_sim(cfg, seed, poses, oracle)
    write_taught_csv(out, taught)
    ok = sum(e.assembled for e in taught)
    console().print(f"wrote {out}: {len(taught)} taught poses, {ok} passed the camera test")


COMMANDS = {"snapshot": snapshot, "config": config_cmd, "teach": teach}
