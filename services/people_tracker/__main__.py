"""``python -m services.people_tracker --help``"""

import sys

from services.people_tracker.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
