"""``python -m fftpillar``: the same program as the ``fftpillar`` command."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
