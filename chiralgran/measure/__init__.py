"""Measurements on driven packings: elastic tensor and emergent spin (freud style:
configure an object with the protocol, call ``compute(atoms)`` (returns ``self``), read
the results as properties).

Modules: :mod:`~chiralgran.measure.elastic` (the step-strain protocol and
:class:`ElasticTensor`), :mod:`~chiralgran.measure.series` (the recorded stress-strain
series), :mod:`~chiralgran.measure.fit` (the pure fit of C), :mod:`~chiralgran.measure.spin`
(:class:`EmergentSpin`).
"""
from .elastic import (ElasticTensor, LinearityWarning, contact_statistics, elastic_tensor,
                      static_elastic_tensor)
from .fit import (MODULI, ElasticFit, block_average, fit_elastic_tensor, fit_slope,
                  named_moduli, named_moduli_err)
from .series import StressStrainSeries
from .spin import EmergentSpin, emergent_spin, steps_per_period

__all__ = ["ElasticTensor", "EmergentSpin", "elastic_tensor", "emergent_spin",
           "LinearityWarning", "block_average", "fit_slope", "fit_elastic_tensor",
           "ElasticFit", "StressStrainSeries", "MODULI", "named_moduli", "named_moduli_err",
           "static_elastic_tensor", "steps_per_period", "contact_statistics"]
