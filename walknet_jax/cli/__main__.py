"""``python -m walknet_jax.cli``: the ``walknet`` console script."""

import sys

from walknet_jax.cli import main

sys.exit(main())
