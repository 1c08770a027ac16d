from hydrosize.cli import app; app()
