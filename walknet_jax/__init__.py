"""walknet_jax: the Walknet stick-insect walking controller in pure JAX (see README.md)."""

__version__ = "0.1.0"
