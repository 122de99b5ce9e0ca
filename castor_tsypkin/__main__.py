"""``python -m castor_tsypkin`` runs the command-line interface."""
from .cli import _exit, main

if __name__ == "__main__":
    _exit(main())
