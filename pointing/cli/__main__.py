import sys

from pointing.cli.main import main

sys.exit(main())
