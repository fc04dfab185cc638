"""``python -m ehss_design``: the same as the ``ehss-design`` command."""

import sys

try:
    from ehss_design.cli import main
except KeyboardInterrupt:          # Ctrl-C while Python is still importing the command line
    print("ehss-design: error: interrupted", file=sys.stderr)
    if "--json" in sys.argv[1:]:
        print('{"error": {"message": "interrupted", "field": null, "value": null, "exit_status": 130}}')
    sys.exit(130)

sys.exit(main())
