"""``python -m castor_tsypkin`` runs the command-line interface."""
from .cli import console_main

if __name__ == "__main__":
    console_main()
