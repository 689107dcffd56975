"""Two-minute temperature forecast: a closed-loop NARX network run in numpy, with baselines.

The onboard path (this package) needs numpy only: the model as arrays (`model_arrays`;
the file is `packtherm.drivers.model_file`'s), the input history the 1 Hz loop fills
(`history`), input scenarios for the unknown future (`scenarios`), the closed loop
(`closed_loop`), the physics and naive baselines (`baselines`) and the `Forecaster` that
puts them together (`forecaster`). Training lives in `train_lm` and `torch_narx`, the only
modules that import torch; `dataset` and `evaluation` are the numpy halves of training
and of the offline evaluation.
"""

from .channels import CHANNELS, FEATURES, FeatureContext
from .forecaster import Forecast, Forecaster, ForecastError, HeatFactors
from .history import InputHistory
from .model_arrays import ModelFileError, model_from_arrays, model_to_arrays
from .network import NarxModel, NarxSpec
from .scenarios import SCENARIOS

__all__ = [
    "CHANNELS",
    "FEATURES",
    "SCENARIOS",
    "FeatureContext",
    "Forecast",
    "ForecastError",
    "Forecaster",
    "HeatFactors",
    "InputHistory",
    "ModelFileError",
    "NarxModel",
    "NarxSpec",
    "model_from_arrays",
    "model_to_arrays",
]
