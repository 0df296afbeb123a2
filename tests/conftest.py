"""Shared test set-up: the helpers module (tests/helpers.py) importable from every test
module whatever pytest's import mode."""
import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)
