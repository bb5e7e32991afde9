"""``python -m services.nav --help``"""

import sys

from services.nav.spec import SPEC
from shared.service import run_service

if __name__ == "__main__":
    sys.exit(run_service(SPEC))
