import sys

from skgranular.cli.main import main

sys.exit(main())
