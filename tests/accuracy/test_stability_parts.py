"""The two newer parts of the stability map are real solver runs and show the physics they claim."""

import pytest

from analysis.accuracy.cases import run_case
from analysis.accuracy.config import CoupledSubstepsGrid, PressureChannelGrid


def _channel(drho):
    s = PressureChannelGrid().model_dump()
    return run_case("pressure_channel", dict(s, density_variation=drho))


@pytest.mark.parametrize("drho", [0.02, 0.08])
def test_density_variation_lowers_darcy_velocity_by_half_of_it(drho):
    """The LBM carries pressure as density (p = c_s^2 rho). Between two pressure faces the mass flux
    keeps the incompressible law (mu = rho nu), so the Darcy (volume) velocity u = m / rho falls by the
    mean excess density, drho / (2 rho) (Krueger et al. 2017, sec. 4.5): within 10% of that, higher
    orders (inertia, O(drho^2)) being the rest. The pressure stays linear: its gradient error is far
    smaller."""
    r = _channel(drho)
    assert r["error_signed"] < 0
    assert r["error"] == pytest.approx(drho / 2, rel=0.1)
    assert r["gradient_error"] < 0.05 * r["error"]


def test_coupled_error_falls_with_dem_substeps():
    """Sphere settling onto the floor, coupled LBM-PSM-DEM: the trajectory converges to the run at 40
    substeps as the substeps resolve the contact; from 5 substeps (3.3 steps per contact time) it is
    within 0.1% of a diameter (the Verlet step resolves the contact from a few steps per contact)."""
    s = CoupledSubstepsGrid().model_dump()
    errs = [run_case("coupled_substeps", dict(s, substeps=n)) for n in (2, 5)]
    assert not any(e["unstable"] for e in errs)
    assert errs[1]["error"] < errs[0]["error"] / 10
    assert errs[1]["error"] < 1e-3
    assert errs[0]["rest_height_over_d"] == pytest.approx(0.5, abs=0.01)  # at rest on the floor
