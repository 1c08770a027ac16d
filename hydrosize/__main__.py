"""Run the command line as ``python -m hydrosize``."""
from hydrosize.cli import app

app()
