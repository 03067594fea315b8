"""Identification of the boom's inertial and friction parameters (thesis section 2.2, Eq. 2.13).

Layering: everything here except :mod:`.experiment` imports only the model layer (layer 1),
``breaker.errors`` and ``breaker.signals``, so it sits with the model: the regressor
(:mod:`.regressor`), base parameters (:mod:`.base_parameters`), physically consistent least
squares (:mod:`.estimate` with the log-det barrier solver :mod:`.barrier`; log-Cholesky helpers
in :mod:`.physical`), signal processing (:mod:`.log`, :mod:`.processing`), excitation design
(:mod:`.excitation`), synthetic logs for tests (:mod:`.synthetic`) and the URDF write-back
(:mod:`.urdf_io`). Two modules are layer 4 (they import ``breaker.plants`` and
``breaker.control``) and are not imported here, so ``import breaker.identification`` stays
model-only: :mod:`.experiment` (runs an excitation closed loop on a plant, decodes CAN logs)
and :mod:`.force_check` (the force-estimation comparison on the simulator).

Typical use::

    data = prepare(boom, ExperimentLog.load("run.npz"))
    result = identify(boom, data)
    write_results(boom, result.bodies, result.friction, "out/", result.summary())
"""

from breaker.identification.estimate import (
    BodyInertia,
    FrictionEstimate,
    IdentificationResult,
    identify,
)
from breaker.identification.log import ExperimentLog
from breaker.identification.processing import (
    FilterSettings,
    IdentificationData,
    prepare,
)
from breaker.identification.urdf_io import (
    friction_toml,
    perturbed_urdf,
    urdf_with_inertials,
    write_results,
)

__all__ = [
    "BodyInertia",
    "ExperimentLog",
    "FilterSettings",
    "FrictionEstimate",
    "IdentificationData",
    "IdentificationResult",
    "friction_toml",
    "identify",
    "perturbed_urdf",
    "prepare",
    "urdf_with_inertials",
    "write_results",
]
