"""The Dynamic Weighting model (DWmod): categories, frequencies, weights, motor orders.

Pure numpy; imports nothing from :mod:`sim` or :mod:`robot`, so it runs unchanged on a
real robot. Start with :class:`DynamicWeighting`.
"""

#: The package version (``pyproject.toml`` reads it from here), recorded in every output.
__version__ = "0.1.0"

from dwmod.categories import CategorySpace, category_frequencies
from dwmod.config import ModelConfig
from dwmod.model import DynamicWeighting, MotorOrder, Observations
from dwmod.weights import STRATEGIES, binary_weight, dynamic_weight, make_strategy

__all__ = [
    "CategorySpace", "category_frequencies", "DynamicWeighting", "ModelConfig", "MotorOrder", "Observations",
    "STRATEGIES", "binary_weight", "dynamic_weight", "make_strategy",
]
