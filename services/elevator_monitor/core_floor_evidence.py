"""Evidence for the barometric floor monitor: robust pressure levels, the day's baseline, and
the posterior over the floors an elevator serves.

Method. The pressure at a stop is  p = B(t) - k H(f) + c(t) + e,  with B the outdoor
(weather) pressure referred to the lowest floor, k = rho g [Pa/m] (the calibrated Pa per storey
divided by the nominal storey height), H(f) the barometric height of floor f from the building
file (storeys of their own heights), c a transient (HVAC pulses, shaft doors: a few to about
12 Pa, seconds to a minute long) and e sensor noise.

- Levels are medians over a whole interval (the stop's stationary samples, the last seconds
  before departure), not snapshots: a short pulse inside the interval does not move them.
  Their standard error is 1.2533 sigma / sqrt(n) (efficiency of the median, Huber, "Robust
  Statistics", 2nd ed., ch. 3), sigma from the MAD but never below the sensor noise.
- The baseline B is a robust straight line (Tukey's biweight, IRLS on 1 s bin means; Huber
  ch. 7, Tukey's bisquare) through the samples of the last minutes at known floors, in
  reference-floor coordinates  b = p + k H(f): pulses shorter than half the window are
  rejected, the tide's slope is followed.
- Transients as hypotheses about the stop (a mixture likelihood): the transient that was on
  at departure (p_ref - B) *persists*, or it has *ended* (c = 0 at the stop), or a *new* one of
  at most ``transient_pa`` began (uniform, convolved with the Gaussian errors), or a new one
  adds to the persisting one, or two new ones overlap (their sum: triangular over twice that).
  Each candidate floor's likelihood sums the hypotheses; the posterior over served floors
  (uniform prior) decides. A floor is confirmed only when its
  posterior is decisive, so two floors that explain the data about equally well are refused,
  never guessed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

MEDIAN_EFFICIENCY = 1.2533  # sd(median) / sd(mean) for Gaussian samples
MAD_TO_SD = 1.4826


@dataclass(frozen=True)
class Level:
    value_pa: float
    sd_pa: float  # standard error of value_pa
    n: int
    t_mid_s: float


@dataclass(frozen=True)
class Baseline:
    """b(t) = b0 + slope (t - t0): outdoor pressure referred to height 0 (robust line)."""

    b0_pa: float
    slope_pa_s: float
    t0_s: float
    sd_pa: float  # standard error of b at t0
    span_s: float

    def at(self, t_s: float) -> float:
        return self.b0_pa + self.slope_pa_s * (t_s - self.t0_s)


@dataclass(frozen=True)
class Candidate:
    floor_id: str
    posterior: float
    residual_pa: float  # observed minus expected pressure change, relative to the reference
    expected_dp_pa: float


def robust_level(t_s: np.ndarray, p_pa: np.ndarray, noise_pa: float) -> Level | None:
    """Median of an interval and its standard error (MAD scale, floored at the sensor noise)."""
    n = len(p_pa)
    if n == 0:
        return None
    med = float(np.median(p_pa))
    mad = float(np.median(np.abs(p_pa - med))) * MAD_TO_SD if n >= 5 else noise_pa
    sigma = max(noise_pa, mad)
    return Level(med, MEDIAN_EFFICIENCY * sigma / math.sqrt(n), n, float(0.5 * (t_s[0] + t_s[-1])))


def fit_baseline(
    t_s: np.ndarray,
    b_pa: np.ndarray,
    n: np.ndarray,
    noise_pa: float,
    max_slope_pa_s: float = 0.03,
    min_span_s: float = 60.0,
) -> Baseline | None:
    """Robust line through 1 s bin means of reference-floor pressure b (Tukey biweight, IRLS);
    ``n`` samples per bin. The weather cannot drift faster than ``max_slope_pa_s``: the slope is
    clamped to it (a pulse edge near the end of a short window would otherwise tilt the line)."""
    if len(t_s) < 10 or t_s[-1] - t_s[0] < min_span_s:
        return None
    sig_bin = noise_pa / np.sqrt(np.maximum(n, 1))
    t0 = float(t_s[-1])
    x = t_s - t0
    w = np.ones_like(b_pa)
    coef = np.array([float(np.median(b_pa)), 0.0])
    for _ in range(8):
        if np.count_nonzero(w > 0) < 3:
            break
        sw = np.sqrt(w)
        coef, *_ = np.linalg.lstsq(np.stack([sw, x * sw], axis=1), b_pa * sw, rcond=None)
        if abs(coef[1]) > max_slope_pa_s:
            slope = math.copysign(max_slope_pa_s, coef[1])
            coef = np.array([float(np.sum(w * (b_pa - slope * x)) / np.sum(w)), slope])
        u = (b_pa - coef[0] - coef[1] * x) / (4.685 * np.maximum(sig_bin, 0.5))
        w = np.where(np.abs(u) < 1, (1 - u * u) ** 2, 0.0)
    good = w > 0.5
    ng = max(1, int(np.count_nonzero(good)))
    resid = b_pa - coef[0] - coef[1] * x
    scatter = float(np.sqrt(np.mean(resid[good] ** 2))) if ng > 2 else noise_pa
    # standard error at the newest end of a line fit: about 2 sigma / sqrt(n) for even spacing
    sd = max(scatter, float(np.median(sig_bin))) * 2.0 / math.sqrt(ng)
    return Baseline(float(coef[0]), float(coef[1]), t0, sd, float(t_s[-1] - t_s[0]))


def _gauss(r: np.ndarray, s: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * (r / s) ** 2) / (s * math.sqrt(2 * math.pi))


def _uniform(r: np.ndarray, half_pa: float, s: np.ndarray) -> np.ndarray:
    """Density of U[-half, half] convolved with N(0, s)."""
    return (ndtr((r + half_pa) / s) - ndtr((r - half_pa) / s)) / (2 * half_pa)


def _ramp(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """max(x, 0) convolved with N(0, s): x Phi(x/s) + s phi(x/s)."""
    z = x / s
    return x * ndtr(z) + s * np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


def _triangular(r: np.ndarray, half_pa: float, s: np.ndarray) -> np.ndarray:
    """Density of the sum of two U[-half, half] (triangular on [-2 half, 2 half]) convolved with
    N(0, s): the second difference of the smoothed ramp, step 2 half."""
    w = 2 * half_pa
    return (_ramp(r + w, s) - 2 * _ramp(r, s) + _ramp(r - w, s)) / (w * w)


@dataclass(frozen=True)
class TransientModel:
    transient_pa: float = 12.0  # the largest single transient [Pa]
    w_persist: float = 0.35  # the transient on at departure persists at the stop
    w_ended: float = 0.3  # no transient at the stop
    w_new: float = 0.2  # a new one, |c| <= transient_pa
    w_added: float = 0.1  # the one at departure persists and a new one adds to it
    w_double: float = 0.05  # two new ones overlapping: their sum (triangular on +-2 transient_pa)


def floor_posterior(
    dp_obs_pa: float,
    expected_dp_pa: dict[str, float],
    sd_rel_pa: np.ndarray | float,
    ref_transient_pa: float | None,
    sd_abs_pa: np.ndarray | float,
    model: TransientModel,
) -> list[Candidate]:
    """Posterior over candidate floors, best first.

    dp_obs_pa: stop level minus the reference level (just before departure); expected_dp_pa:
    floor -> expected change from the anchor; sd_rel_pa: Gaussian error of dp per candidate (noise,
    calibration spread, drift); ref_transient_pa: the transient at departure (reference minus the
    baseline; None without a baseline: the "ended" and "new" hypotheses then use dp itself);
    sd_abs_pa: the Gaussian error per candidate when the baseline is used instead of the reference.
    """
    floors = list(expected_dp_pa)
    if not floors:
        return []
    exp = np.array([expected_dp_pa[f] for f in floors])
    r_rel = dp_obs_pa - exp
    s_rel = np.broadcast_to(np.asarray(sd_rel_pa, float), r_rel.shape)
    if ref_transient_pa is None:
        r_abs, s_abs = r_rel, s_rel
    else:
        r_abs = r_rel + ref_transient_pa  # p_stop - (B - k H(f)): the stop's own transient
        s_abs = np.broadcast_to(np.asarray(sd_abs_pa, float), r_rel.shape)
    t = model.transient_pa
    like = (
        model.w_persist * _gauss(r_rel, s_rel)
        + model.w_ended * _gauss(r_abs, s_abs)
        + model.w_new * _uniform(r_abs, t, s_abs)
        + model.w_added * _uniform(r_rel, t, s_rel)
        + model.w_double * _triangular(r_abs, t, s_abs)
    )
    total = float(like.sum())
    post = like / total if total > 0 else np.full(len(floors), 1.0 / len(floors))
    order = np.argsort(-post)
    return [Candidate(floors[i], float(post[i]), float(r_rel[i]), float(exp[i])) for i in order]
