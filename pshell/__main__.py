"""``python -m pshell [DECK] ...``: see :mod:`pshell.cli`."""

from .cli import main

raise SystemExit(main())
