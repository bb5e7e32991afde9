"""``python -m services.elevator_monitor --help``"""

import sys

from services.elevator_monitor.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
