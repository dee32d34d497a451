"""Build every FMU into build/fmus/ (only what changed; --force for all)."""

import sys

from cosim.setup.fmus import main

if __name__ == "__main__":
    sys.exit(main())
