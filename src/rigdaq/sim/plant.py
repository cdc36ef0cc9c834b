"""Simulated leaf spring: the EPLS model of rigdaq.analysis.epls driven sample by sample.

Two springs ship with the virtual rig (``rigs/sim/*.sim.yaml``, documented in
``docs/virtual-rig.md``), shaped like those of Kat (2012):

- the **multi-leaf spring**, elastic-nonlinear (Table 3.3) with k = 4.5e6, kL = 1.56e6,
  kUL = 1.30e6 N/m and fy = 0.869 (Table 3.2, loop 1): the loading line reaches about -50 kN at
  -32 mm, the thesis's outer loop (TP = -4.983e4 N, Table 3.2; 51.9 kN at -32 mm, Table 4.1);
- the **parabolic spring**, elastic-linear (Table 3.1; the thesis uses that formulation for it
  because its loop is much smaller and its transition rapid) with k = 3.2e6, kL = 1.10e6 and
  kUL = 1.02e6 N/m.

The spring force is rate-independent, as the thesis measured (0.05 to 4 Hz), so the plant has no
dynamics of its own: force is a function of the displacement history only.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rigdaq.analysis.epls import MODELS, ElasticLinear, ElasticNonlinear, Stepper
from rigdaq.config.truth import AnySpringTruth, BoucWenTruth, SpringTruth, StickSlipTruth
from rigdaq.sim.springs import BoucWenSpring, SpringStepper, StickSlipSpring

MULTILEAF = SpringTruth(model="elastic-nonlinear", k=4.5e6, kL=1.56e6, kUL=1.30e6, fy=0.869)
"""The virtual multi-leaf spring (same values as ``rigs/sim/multileaf.sim.yaml``)."""
PARABOLIC = SpringTruth(model="elastic-linear", k=3.2e6, kL=1.10e6, kUL=1.02e6)
"""The virtual parabolic spring (same values as ``rigs/sim/parabolic.sim.yaml``)."""


def spring_model(spring: SpringTruth) -> ElasticLinear | ElasticNonlinear:
    """The rigdaq.analysis.epls model of a spring truth."""
    if spring.model == "elastic-nonlinear":
        if spring.fy is None:
            raise ValueError("an elastic-nonlinear spring needs a yield fraction fy")
        return ElasticNonlinear(spring.k, spring.kL, spring.kUL, spring.fy)
    cls = MODELS[spring.model]
    if cls is not ElasticLinear:
        raise ValueError(f"spring model {spring.model!r} is not simulated")
    return ElasticLinear(spring.k, spring.kL, spring.kUL)


def plant_model(
    spring: AnySpringTruth,
) -> ElasticLinear | ElasticNonlinear | BoucWenSpring | StickSlipSpring:
    """The force model of any spring truth: an EPLS, or a plant of :mod:`rigdaq.sim.springs`."""
    if isinstance(spring, BoucWenTruth):
        return BoucWenSpring(spring.k, spring.alpha, spring.beta, spring.gamma)
    if isinstance(spring, StickSlipTruth):
        return StickSlipSpring(
            spring.k_layered, spring.k_stick, spring.interfaces, spring.friction, spring.preload
        )
    return spring_model(spring)


class LeafSpringPlant:
    """The spring between the actuator and the hangers: displacement in, spring force out.

    Parameters
    ----------
    spring : SpringTruth, BoucWenTruth or StickSlipTruth
        The simulated spring (the EPLS, or a plant of another kind so that a fit meets model
        error); it starts virgin at x = 0, F = 0.

    Examples
    --------
    >>> plant = LeafSpringPlant(MULTILEAF)
    >>> round(plant.step(-0.032))
    -49920
    """

    def __init__(self, spring: AnySpringTruth) -> None:
        self.spring = spring
        self.model = plant_model(spring)
        self._stepper: Stepper | SpringStepper = self.model.stepper()

    def step(self, x: float) -> float:
        """Move to displacement ``x`` [m]; the spring force [N]."""
        return self._stepper.step(x)

    def advance(self, x: ArrayLike) -> NDArray[np.float64]:
        """Move through a block of displacements [m]; their spring forces [N]."""
        return self._stepper.advance(x)
