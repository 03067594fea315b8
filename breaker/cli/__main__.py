import sys

from breaker.cli import main

sys.exit(main())
