"""Write ``castor_tsypkin/castor/_numeric.py`` from the sympy derivation.

Run from the repository root after changing :mod:`castor_tsypkin.castor.symbolic`:
``python tools/generate_numeric.py``.  ``tests/test_numeric.py`` fails while the file
is out of date.
"""
from pathlib import Path

from castor_tsypkin.castor.symbolic import numeric_module_source

if __name__ == "__main__":
    path = Path(__file__).resolve().parents[1] / "castor_tsypkin" / "castor" / "_numeric.py"
    path.write_text(numeric_module_source())
    print(f"wrote {path}")
