import sys
from pathlib import Path

# test helper modules (doubles, samples) import by their file name
sys.path.insert(0, str(Path(__file__).parent / "unit"))
