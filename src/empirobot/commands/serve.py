"""`empirobot serve --data DIR`: the dashboard of a data folder; and the `--dashboard`
options that `learn`, `run` and `teach` share (`DashboardOpt`, `DashHostOpt`,
`DashPortOpt`, for `empirobot.dashboard.attach_if` around a loop)."""

from __future__ import annotations

from pathlib import Path

from empirobot.commands._common import console, option

DashboardOpt = option(
    bool,
    "--dashboard",
    help="Show the run live in a web page (its address is printed), with STOP and PAUSE.",
)
DashHostOpt = option(
    str,
    "--dashboard-host",
    help="Address the dashboard listens on; any but 127.0.0.1 needs the token the"
    " printed URL carries.",
)
DashPortOpt = option(int, "--dashboard-port", min=0, max=65535, help="Its port (0: a free one).")


def serve(
    data: option(Path, "--data", help="The robot's data folder.") = Path("empirobot-data"),
    host: DashHostOpt = "127.0.0.1",
    port: DashPortOpt = 0,
    seconds: option(
        float, "--seconds", min=0, help="Stop after this long (0: until Ctrl-C)."
    ) = 0.0,
) -> None:
    """The dashboard of a data folder, finished or still being written (read only).

    Shows its episodes, learning curve and memory of reliabilities, and the frames a run
    with --dashboard kept. Ctrl-C ends it.
    """
    import time

    from empirobot.dashboard import watch_folder

    con = console()
    with watch_folder(data, host=host, port=port, say=con.print):
        con.print("watching (read only); Ctrl-C ends")
        t0 = time.monotonic()
        try:
            while not seconds or time.monotonic() - t0 < seconds:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
    con.print("dashboard closed")


GROUP = None
COMMANDS = {"serve": serve}
