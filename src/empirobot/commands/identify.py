"""`empirobot identify IMAGE...`: the vision front end on image files (paper section 2):
each file's blobs and their eq. (1)-(6) features (a table, or JSON lines) and its Fig. 2
picture; a bad file is reported on stderr by name, the others go on (exit 1 if any failed)."""

from __future__ import annotations

import enum
import json
from pathlib import Path

import typer

from empirobot.commands._common import argument, console, option


class ObjectSide(enum.StrEnum):
    """Which side of the threshold the parts are."""

    dark = "dark"
    bright = "bright"


def parse_threshold(text: str) -> int | str:
    """'auto' or an integer 0..256, else a usage error."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        value = int(text)
    except ValueError:
        raise typer.BadParameter(
            f'expected an integer 0..256 or "auto", got {text!r}', param_hint="--threshold"
        ) from None
    if not 0 <= value <= 256:
        raise typer.BadParameter(f"must be in 0..256, got {value}", param_hint="--threshold")
    return value


def identify(
    images: argument(list[Path], help="Image files (PNG, JPEG, BMP, ...)."),
    threshold: option(
        str,
        "--threshold",
        "-t",
        help='Grey threshold T, 0..256 (grey >= T is 1), or "auto" (Otsu).',
    ) = "128",
    object_is: option(
        ObjectSide, "--object", help="The parts are darker or brighter than the table."
    ) = ObjectSide.dark,
    as_json: option(bool, "--json", help="One JSON object per file on stdout.") = False,
    save_binary: option(
        Path | None,
        "--save-binary",
        help="Write the binary image with each blob's outline, centroid and axis "
        "(Fig. 2) here (.png, .jpg or .bmp: the format follows the name); with several "
        "images, OUT-<image stem>.png each. Its folder must exist (a missing last "
        "folder is created); never one of the images.",
    ) = None,
    min_area: option(int, "--min-area", min=1, help="Drop blobs of fewer pixels.") = 20,
) -> None:
    """Find the parts in each image: area, centroid, moments, orientation (eq. 1-6)."""
    from empirobot.report.terminal import FileErrors
    from empirobot.report.terminal_nets import frame_report
    from empirobot.vision.files import binary_outputs, look_at

    t = parse_threshold(threshold)
    outs = binary_outputs(save_binary, images)
    kw = {"threshold": t, "object_is": object_is.value, "min_area": min_area}
    files = FileErrors(len(images))
    for path, out in zip(images, outs, strict=True):
        frame = files.read(look_at, path, save_binary=out, **kw)
        if frame is not None and as_json:
            typer.echo(json.dumps(frame.record()))
        elif frame is not None:
            for item in frame_report(frame, out):
                console().print(item, markup=False, soft_wrap=isinstance(item, str))
    files.finish()


GROUP = None
COMMANDS = {"identify": identify}
