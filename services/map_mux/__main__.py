"""``python -m services.map_mux --help``"""

import sys

from services.map_mux.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
