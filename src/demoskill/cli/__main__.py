import sys

from demoskill.cli import main

sys.exit(main())
