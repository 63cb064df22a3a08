"""Fault diagnosis: a generalized momentum observer, detection, isolation and estimation.

The data flow, one module per stage:

- :mod:`~ftc_pin.diagnosis.observer`: the momentum observer at the control rate
  (:class:`MomentumObserver`), from the measured state and the commanded torque;
- :mod:`~ftc_pin.diagnosis.payload`: what an unmodelled payload adds to the
  residual, linear in its ten inertial parameters, and their least-squares fit;
- :mod:`~ftc_pin.diagnosis.learning`: the model's error learned online (a
  payload, friction, an offset per joint) by a Kalman filter
  (:class:`Learning`, :class:`OnlineModel`);
- :mod:`~ftc_pin.diagnosis.residual`: observer -> post-filter -> payload
  compensation -> learned model (:class:`ResidualGenerator`, :class:`ResidualSettings`);
- :mod:`~ftc_pin.diagnosis.thresholds`: per-joint thresholds from healthy runs;
- :mod:`~ftc_pin.diagnosis.estimate`: the loss of effectiveness by least
  squares with its standard error, and the fault's kind;
- :mod:`~ftc_pin.diagnosis.detect`: the online :class:`Diagnoser`, the
  :class:`Detection` events, the :class:`Diagnosis` of a run and :func:`diagnose`;
- :mod:`~ftc_pin.diagnosis.metrics`: detection delay, isolation accuracy,
  false alarms per hour, estimation error.
"""

from .detect import Detection, DetectorSettings, Diagnoser, Diagnosis, diagnose
from .estimate import KINDS, FaultFit, fit_fault, loe_estimate, sliding_loe_estimate
from .learning import Learning, OnlineModel
from .observer import MomentumObserver, SensorMatch, observer_gain, step_response
from .payload import PayloadObserver, PayloadRegressor, fit_payload, payload_parameters
from .residual import LowPass, ResidualGenerator, ResidualSettings, filter_response, replay
from .thresholds import Thresholds, calibrate_thresholds, persistent_level

__all__ = [
    "KINDS",
    "Detection",
    "DetectorSettings",
    "Diagnoser",
    "Diagnosis",
    "FaultFit",
    "Learning",
    "LowPass",
    "MomentumObserver",
    "OnlineModel",
    "PayloadObserver",
    "PayloadRegressor",
    "ResidualGenerator",
    "ResidualSettings",
    "SensorMatch",
    "Thresholds",
    "calibrate_thresholds",
    "diagnose",
    "filter_response",
    "fit_fault",
    "fit_payload",
    "loe_estimate",
    "observer_gain",
    "payload_parameters",
    "persistent_level",
    "replay",
    "sliding_loe_estimate",
    "step_response",
]
