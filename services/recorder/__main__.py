"""``python -m services.recorder --config deploy/params/recorder.yaml --robot r1``"""

import sys

from services.recorder.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
