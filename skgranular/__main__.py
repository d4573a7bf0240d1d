import sys

try:
    from skgranular.cli.main import main

    code = main()
except KeyboardInterrupt:
    # Ctrl-C from the first instant, before main's own handler is in place (while the
    # command line imports, or as main is called): one line and 130, as main's own
    print("skgranular: interrupted; no partial output written", file=sys.stderr)
    code = 130

sys.exit(code)
