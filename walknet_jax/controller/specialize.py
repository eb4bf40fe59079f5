"""Static specialisation of a ``Config`` to concrete ``Params`` (kinematic throughput).

Parts of the controller cost every step whether or not they can act:

* the coordination channels: one unit per (rule, sender, receiver), 216, of which the presets
  use 56 (both walking directions); ``Config.rule_edges`` carries only the listed edges
  (``channels.py``: the same code on the shorter list, the same shifts up to float rounding of
  the per-receiver sums);
* rule 6, the treading-on-tarsus reflex (``rule6.py``): off exactly when ``Rule6Params.gain``
  is 0 (the presets); ``Config.rule6 = False`` compiles it out;
* the motivation network's ``W @ o``: dense 34 × 34 per configuration, of which the presets
  use 104 weights (at most 4 per unit); ``Config.motivation_connections`` sums only those, and
  where the whole batch has the same weights (a sweep that does not vary them) and JAX runs
  on the CPU, ``Config.motivation_weights`` makes them constants: one matrix product over the
  batch;
* searching and the levator reflex (``swing_reflexes.py``): off exactly when both gains are 0
  (the presets); ``Config.swing_reflexes = False`` compiles them out;
* the step-to-step PEP jitter (``pep.jitter``, a PRNG draw every step): off exactly when
  ``RuleParams.pep_jitter`` is 0 (the presets); ``Config.pep_jitter = False`` compiles it out;
* the motor-primitive and swing-starter units (``primitives.py``, 30 of the 64 units): unused
  exactly when no weight reaches them and ``primitive_gating`` is 0 (every preset but
  ``hector2021``); ``Config.primitive_units = False`` carries the seed's 34 units only, so those
  presets compute exactly what they did before the units existed.

The Config defaults (``None``) keep everything in: every channel, rule 6 and the reflexes
are traced and switched by their Params, so a function that traces Params (a fit, a gradient, a
user's own jit) behaves as before. ``specialize`` is applied by ``rollout.rollout`` and
``rollout.rollout_batch`` to concrete Params: it fills each ``None`` from the Params (the edge
list of their non-zero tables, off where a gain is 0 over the whole batch) and checks a value
the caller set against the Params, so a feature switched on in the Params is never silently
dropped by a static switch. Params with another edge pattern or a switched-on feature give
another Config, i.e. one more compilation.
"""

from __future__ import annotations

import jax
import numpy as np

from walknet_jax.controller import channels, motivation, primitives
from walknet_jax.types import Config, Params


def _concrete(params: Params) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(params))


def check(params: Params, cfg: Config) -> None:
    """Raise ``ValueError`` if a static switch of ``cfg`` drops something ``params`` turns on.

    Args:
        params: concrete parameters (any leading batch axes).
        cfg: configuration whose ``rule6``, ``swing_reflexes`` and ``rule_edges`` are checked.
    """
    if cfg.rule6 is False and np.any(np.asarray(params.rule6.gain) != 0):
        raise ValueError("Config.rule6=False but Params.rule6.gain != 0: rule 6 would be off")
    reflex = params.swing_reflex
    gains = np.concatenate([np.ravel(reflex.search_gain), np.ravel(reflex.levator_gain)])
    if cfg.swing_reflexes is False and np.any(gains != 0):
        raise ValueError(
            "Config.swing_reflexes=False but a search/levator gain != 0: it would be off"
        )
    if cfg.pep_jitter is False and np.any(np.asarray(params.rules.pep_jitter) != 0):
        raise ValueError(
            "Config.pep_jitter=False but Params.rules.pep_jitter != 0: it would be off"
        )
    if cfg.primitive_units is False and primitives.used(params.motivation):
        raise ValueError(
            "Config.primitive_units=False but Params.motivation uses the primitive units "
            "(a weight to or from them, or primitive_gating != 0): they would be off"
        )
    if cfg.motivation_connections is not None:
        have = set(cfg.motivation_connections)
        missing = [c for c in motivation.connections_of(params.motivation.weights) if c not in have]
        if missing:
            raise ValueError(
                f"Config.motivation_connections lacks non-zero weights (target, source): "
                f"{missing[:8]}{' …' if len(missing) > 8 else ''}"
            )
    if cfg.motivation_weights is not None:
        values = motivation.weights_at(params.motivation.weights, cfg.motivation_connections)
        if values != tuple(cfg.motivation_weights):
            raise ValueError(
                "Config.motivation_weights differ from Params.motivation.weights (or these "
                "differ across the batch)"
            )
    if cfg.rule_edges is not None:
        missing = channels.missing_edges(params.rules, cfg.rule_edges)
        if missing:
            raise ValueError(
                f"Config.rule_edges lacks edges the rule tables use (rule, sender, receiver): "
                f"{missing[:8]}{' …' if len(missing) > 8 else ''}"
            )


def specialize(params: Params, cfg: Config) -> Config:
    """``cfg`` with its ``None`` switches decided from concrete ``params`` (see module doc).

    Traced Params (inside a jit, grad or vmap) return ``cfg`` unchanged: the fully general
    controller (every channel, ``channels.ALL_EDGES``).

    Args:
        params: parameters of one hexapod or a batch (any leading axes).
        cfg: static configuration.

    Returns:
        Config with ``rule_edges`` (sorted triples), ``motivation_connections`` (and
        ``motivation_weights`` where the batch shares them), ``rule6``, ``swing_reflexes``,
        ``pep_jitter`` and ``primitive_units`` set.
    """
    if not _concrete(params):
        return cfg
    check(params, cfg)
    changes = {}
    if cfg.rule_edges is None:
        changes["rule_edges"] = channels.edges_for(params.rules)
    if cfg.motivation_connections is None:
        weights = np.asarray(params.motivation.weights)  # one host copy for both reads
        changes["motivation_connections"] = motivation.connections_of(weights)
        # CPU only. On an H100 the kinematic closed loop with this product and the kinematic
        # body's support test ran 14-27 % slower than before; with the product CPU-only it runs
        # as fast as before both (2026-12-14, results/benchmarks.md), so the product, a matrix
        # kernel of its own in every step, was the cost and the GPU keeps the gathered sum.
        if cfg.motivation_weights is None and jax.default_backend() == "cpu":
            changes["motivation_weights"] = motivation.weights_at(
                weights, changes["motivation_connections"]
            )
    if cfg.rule6 is None and not np.any(np.asarray(params.rule6.gain) != 0):
        changes["rule6"] = False
    reflex = params.swing_reflex
    gains = np.concatenate([np.ravel(reflex.search_gain), np.ravel(reflex.levator_gain)])
    if cfg.swing_reflexes is None and not np.any(gains != 0):
        changes["swing_reflexes"] = False
    if cfg.pep_jitter is None and not np.any(np.asarray(params.rules.pep_jitter) != 0):
        changes["pep_jitter"] = False
    if cfg.primitive_units is None and not primitives.used(params.motivation):
        changes["primitive_units"] = False
    return cfg.replace(**changes)
