"""Two-minute temperature forecast: a closed-loop NARX network run in numpy, with baselines.

The onboard path (this package) needs numpy only: a model file (`model_file`), the input
history the 1 Hz loop fills (`history`), input scenarios for the unknown future
(`scenarios`), the closed loop (`closed_loop`), the physics and naive baselines
(`baselines`) and the `Forecaster` that puts them together (`forecaster`). Training lives
in `train_lm` and is the only module that imports torch; `dataset` and `evaluation` are
the numpy halves of training and of the offline evaluation.
"""

from .channels import CHANNELS, FEATURES, FeatureContext
from .forecaster import Forecast, Forecaster, ForecastError
from .history import InputHistory
from .model_file import ModelFileError, load_model, save_model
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
    "InputHistory",
    "ModelFileError",
    "NarxModel",
    "NarxSpec",
    "load_model",
    "save_model",
]
