import sys

try:
    from skgranular.cli.main import main
except KeyboardInterrupt:  # Ctrl-C from the first instant: one line and 130, as main's own
    print("skgranular: interrupted; no partial output written", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
