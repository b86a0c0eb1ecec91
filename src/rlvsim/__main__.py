"""``python -m rlvsim``: the command line."""

from rlvsim.cli import app

app(prog_name="rlvsim")
