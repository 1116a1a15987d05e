"""``python -m kinoreach`` runs the command line."""

from .app.cli import run

run()
