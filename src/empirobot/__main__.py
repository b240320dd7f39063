"""`python -m empirobot` runs the command line."""

from empirobot.cli import app

app(prog_name="empirobot")
