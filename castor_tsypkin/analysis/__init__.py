"""Analyses on top of the relay engine: prediction, sweeps and studies."""
from .prediction import Prediction, predict

__all__ = ["Prediction", "predict"]
