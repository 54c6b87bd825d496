"""Allow ``python -m daimyo_mdao.cli``."""

import sys

from daimyo_mdao.cli import main

if __name__ == "__main__":
    sys.exit(main())
