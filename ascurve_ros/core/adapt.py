"""
Take the ringing frequency the vibration monitor fitted as the model frequency of the next move.

Pure decision logic for the profile server's ``adapt_frequency`` option: given the model
natural frequency and one move's ``vibration_report`` values, return the new model frequency or
``None`` with the reason it was not adapted. A report is used only when the move rang above
its tolerance after its end (otherwise there is nothing to learn and no need to), the fit is
finite and its relative 1-sigma uncertainty is at most ``max_uncertainty``; the step towards the
estimate is bounded by ``max_step`` (relative), so one bad move cannot throw the model far off.
"""

from dataclasses import dataclass
import math
from typing import Optional

from ascurve_ros.messages import VibrationReport

from .validation import check_positive, check_range


@dataclass(frozen=True)
class Adaptation:
    """
    The outcome of one report.

    Attributes
    ----------
    new_fn_hz : float or None
        The model frequency to use from the next move, or None to keep the current one.
    reason : str
        What was decided and why, for the log.
    estimate_hz : float
        The monitor's estimate (NaN when it had none).

    """

    new_fn_hz: Optional[float]
    reason: str
    estimate_hz: float


def _number(value):
    """Return a report's number, NaN when it is absent."""
    return math.nan if value is None else float(value)


def adapt_frequency(model_fn_hz, report, max_step=0.2, max_uncertainty=0.005):
    """
    Decide the next model frequency from one move's vibration report.

    Parameters
    ----------
    model_fn_hz : float
        Current model natural frequency [Hz], > 0.
    report : VibrationReport or dict
        The report, or its key/values (text or numbers); it uses ``fn_estimate_hz``,
        ``fn_uncertainty_hz``, ``residual_peak``, ``tolerance`` and ``complete``.
    max_step : float
        Largest relative change of the model frequency per report, in (0, 1].
    max_uncertainty : float
        Largest relative 1-sigma uncertainty of the fit that is trusted, > 0.

    Returns
    -------
    Adaptation
        The new frequency (or None) and the reason.

    Examples
    --------
    >>> a = adapt_frequency(15.87, {'fn_estimate_hz': '14.3', 'fn_uncertainty_hz': '0.01',
    ...                             'residual_peak': '0.3', 'tolerance': '0.1'})
    >>> a.new_fn_hz
    14.3

    """
    fn = check_positive('model_fn_hz', model_fn_hz)
    max_step = check_range('max_step', max_step, 1e-9, 1.0)
    max_uncertainty = check_positive('max_uncertainty', max_uncertainty)
    if not isinstance(report, VibrationReport):
        report = VibrationReport.from_values(report)
    est = _number(report.fn_estimate_hz)
    std = _number(report.fn_uncertainty_hz)
    peak = _number(report.residual_peak)
    tol = _number(report.tolerance)
    if report.complete is False:
        return Adaptation(None, 'move data incomplete: not used', est)
    if not (math.isfinite(peak) and math.isfinite(tol)) or peak <= tol:
        return Adaptation(None, 'residual peak %.3g within the tolerance %.3g: nothing to adapt'
                          % (peak, tol), est)
    if not (math.isfinite(est) and est > 0.0 and math.isfinite(std)):
        return Adaptation(None, 'no usable frequency fit (estimate %r, uncertainty %r)'
                          % (est, std), est)
    if std > max_uncertainty * est:
        return Adaptation(None, 'fit too poor: %.4g +- %.3g Hz (%.2f %% > %.2f %%)'
                          % (est, std, 100 * std / est, 100 * max_uncertainty), est)
    lo, hi = fn * (1.0 - max_step), fn * (1.0 + max_step)
    new = min(max(est, lo), hi)
    clipped = ' (step bounded to %g %%)' % (100 * max_step) if new != est else ''
    return Adaptation(new, 'model fn %.4g -> %.4g Hz from the fitted ringing %.4g +- %.2g Hz%s'
                      % (fn, new, est, std, clipped), est)
