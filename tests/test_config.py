"""The config validates every field, names it, and round-trips."""

import pytest

from hazard_search_env.core.config import HazardSearchConfig


def test_defaults_follow_the_paper():
    c = HazardSearchConfig()
    assert (c.sensor_p_fn, c.sensor_sigma, c.sensor_radius) == (0.05, 2.0, 6.0)
    assert (c.hazard_p_s, c.hazard_sigma, c.hazard_radius) == (0.1, 1.5, 2.0)
    assert (c.max_targets, c.max_hazards, c.base_station) == (4, 2, (1.0, 1.0))
    assert c.sample_spacing <= c.hazard_sigma / 2
    assert c.failure_model.peak == pytest.approx(0.9)


def test_round_trip():
    c = HazardSearchConfig(n_robots=2, width=10.0, refine_rule="conserving")
    assert HazardSearchConfig.from_dict(c.to_dict()) == c


@pytest.mark.parametrize(
    "field, value",
    [("width", -1.0), ("n_robots", 0), ("tau_o", 1.5), ("tau_e", 0.9), ("p_fp", 0.0),
     ("max_targets", -1), ("sensor_sigma", -2.0), ("refine_rule", "magic"),
     ("base_station", (50.0, 1.0)), ("sample_spacing", 2.0), ("max_cycles", 0),
     ("n_robots", 2.5), ("shared_belief", "yes")],
)
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        HazardSearchConfig().replace(**{field: value})


def test_unknown_key_raises():
    with pytest.raises(ValueError, match="unknown config keys"):
        HazardSearchConfig.from_dict({"widht": 3.0})
    with pytest.raises(ValueError, match="unknown config keys"):
        HazardSearchConfig().replace(bogus=1)
