"""Run the command line as ``python -m hydrosize``."""
from hydrosize.cli import app

__all__ = []

if __name__ == "__main__":
    app()
