"""``python -m services.task_planner --help``"""

import sys

from services.task_planner.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
