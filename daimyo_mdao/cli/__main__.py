"""Allow ``python -m daimyo_mdao.cli``."""

import sys

from daimyo_mdao.cli import main

sys.exit(main())
