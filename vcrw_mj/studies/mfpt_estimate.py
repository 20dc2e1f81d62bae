"""The MFPT estimates of ``vcrw mfpt`` and its summary table, shared by its Monte
Carlo part (vcrw_mj.studies.mfpt, which explains the estimator), its Markov-chain
part (vcrw_mj.studies.markov) and its figure (vcrw_mj.studies.mfpt_plot)."""
from __future__ import annotations

import math
from dataclasses import dataclass

from . import sweep_store as store

#: Confidence level of the intervals.
CONFIDENCE = 0.95
#: The friction law of every study here: uneven ground holds its feet (no slip).
FRICTION = "no_slip"

SUMMARY_RESULTS = ("sigma", "corr", "method", "mfpt_steps", "ci_low", "ci_high",
                   "trials", "failures", "censored", "max_steps", "confidence", "detail")
#: The text columns of the tables.
TEXT = ("model", "engine", "friction", "status", "failure_reason", "method", "detail")


def summary_columns(model: str) -> list[str]:
    return store.study_columns(model, SUMMARY_RESULTS)


@dataclass(frozen=True)
class Estimate:
    """An MFPT estimate [steps] with its interval at ``confidence``."""

    mfpt: float
    low: float
    high: float
    trials: int
    failures: int
    censored: int
    confidence: float = CONFIDENCE


def censored_mfpt(steps: list[int], failed: list[bool],
                  confidence: float = CONFIDENCE) -> Estimate:
    """MFPT from trials that failed after ``steps`` completed steps or were censored
    there (vcrw_mj.studies.mfpt's docstring: geometric maximum likelihood,
    Clopper-Pearson)."""
    from scipy.stats import beta

    S = int(sum(steps))
    F = int(sum(bool(f) for f in failed))
    n = len(steps)
    alpha = 1.0 - confidence
    N = S + F                        # step attempts: each either completes or fails
    if F == 0:
        p_lo = 0.0
    else:
        p_lo = float(beta.ppf(alpha / 2, F, N - F + 1))
    p_hi = 1.0 if S == 0 else float(beta.ppf(1 - alpha / 2, F + 1, N - F))
    mfpt = S / F if F else math.inf
    high = (1 - p_lo) / p_lo if p_lo > 0 else math.inf
    low = (1 - p_hi) / p_hi
    return Estimate(mfpt, low, high, n, F, n - F, confidence)


def summary_row(plan, sigma: float, method: str, est: Estimate, detail: str) -> dict:
    """One row of the summary table: ``est`` at ``sigma`` for an mfpt.Plan."""
    return {"model": plan.model, "engine": plan.engine, "friction": FRICTION,
            "sigma": sigma, "corr": plan.corr,
            "method": method, "mfpt_steps": est.mfpt, "ci_low": est.low,
            "ci_high": est.high, "trials": est.trials, "failures": est.failures,
            "censored": est.censored, "max_steps": plan.max_steps,
            "confidence": est.confidence, "detail": detail,
            **plan.p.as_dict(plan.model)}
