"""CC (eq. 6), CE (eq. 7), RMSE and fit % against NumPy/SciPy references."""
import numpy as np
import pytest
from scipy import stats

from simcar.metrics import cc, ce, fit_percent, rmse
from simcar.learn.nn.scoring import scores


@pytest.fixture
def pair():
    rng = np.random.default_rng(1)
    y = rng.normal(size=500)
    return y, 0.8 * y + rng.normal(scale=0.3, size=500) + 0.1


def test_cc_is_pearson(pair):
    y, p = pair
    assert cc(y, p) == pytest.approx(stats.pearsonr(y, p)[0], abs=1e-12)
    assert cc(y, p) == pytest.approx(np.corrcoef(y, p)[0, 1], abs=1e-12)


def test_ce_is_nash_sutcliffe(pair):
    y, p = pair
    assert ce(y, p) == pytest.approx(1 - np.sum((p - y) ** 2) / np.sum((y - y.mean()) ** 2), abs=1e-12)
    assert ce(y, y) == 1.0 and ce(y, np.full_like(y, y.mean())) == pytest.approx(0.0, abs=1e-12)


def test_rmse_and_fit(pair):
    y, p = pair
    assert rmse(y, p) == pytest.approx(np.sqrt(np.mean((y - p) ** 2)))
    assert fit_percent(y, p) == pytest.approx(100 * (1 - np.linalg.norm(y - p) / np.linalg.norm(y - y.mean())))


def test_scores_handle_tiny_and_constant_samples():
    assert scores(np.array([1.0]), np.array([1.0]))["cc"] is None
    s = scores(np.ones(5), np.ones(5))
    assert s["n"] == 5 and s["cc"] is None and s["ce"] is None
