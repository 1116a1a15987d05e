"""``python -m kinoreach`` runs the command line."""

from .cli import run

run()
