"""``python -m services.hw_bridge --help``"""

import sys

from services.hw_bridge.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
