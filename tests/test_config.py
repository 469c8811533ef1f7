"""Configuration: typed, validated, errors name the file and key."""

from types import SimpleNamespace

import pytest

from spot_vapor.config import ConfigError, load_config
from spot_vapor.validation import at_least, non_negative, positive, within


def test_default_config_loads():
    cfg = load_config()
    assert cfg.perception.map_size == 40
    assert cfg.control.command_duration_s <= 0.6


def test_unknown_key_names_file_and_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("control:\n  rate_hz: 10\n  ratehz: 12\n")
    with pytest.raises(ConfigError) as info:
        load_config(bad)
    assert str(bad) in str(info.value) and "control.ratehz" in str(info.value)


def test_bad_value_names_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("sim:\n  lidar:\n    azimuth_count: many\n")
    with pytest.raises(ConfigError, match=r"sim\.lidar\.azimuth_count: expected an integer"):
        load_config(bad)


def test_out_of_range_value_is_rejected(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("control:\n  command_duration_s: 2.0\n")
    with pytest.raises(ConfigError, match=r"control\.command_duration_s"):
        load_config(bad)


def test_yaml_syntax_error_names_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("control: [\n")
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config(bad)


# --- spot_vapor/validation.py: the rules the config dataclasses' validate() methods are written with ---


def test_positive_rejects_zero_and_below():
    obj = SimpleNamespace(a=1, b=0, c=0.0, d=-1e-9, e=1e-9, f=True, g=False, h=-3)
    assert positive(obj, "a", "e", "f") == []
    assert positive(obj, "a", "b", "c", "d", "e", "f", "g", "h") == [
        ("b", "must be > 0"), ("c", "must be > 0"), ("d", "must be > 0"), ("g", "must be > 0"), ("h", "must be > 0")]


def test_non_negative_accepts_zero():
    obj = SimpleNamespace(a=0, b=0.0, c=-0.0, d=False, e=-1, f=-1e-9, g=2.5)
    assert non_negative(obj, "a", "b", "c", "d", "g") == []
    assert non_negative(obj, "e", "a", "f") == [("e", "must be >= 0"), ("f", "must be >= 0")]


def test_at_least_accepts_the_bound():
    obj = SimpleNamespace(one=1, one_f=1.0, true=True, zero=0, false=False, half=0.999, two=2, big=240.0, low=239.99)
    assert at_least(obj, 1, "one", "one_f", "true", "two") == []
    assert at_least(obj, 1, "zero", "one", "false", "half") == [
        ("zero", "must be >= 1"), ("false", "must be >= 1"), ("half", "must be >= 1")]
    assert at_least(obj, 2, "one", "two") == [("one", "must be >= 2")]
    assert at_least(obj, 240, "big", "low") == [("low", "must be >= 240")]
    assert at_least(obj, 240.0, "low") == [("low", "must be >= 240")]   # an integral float bound reads as an int
    assert at_least(obj, 0.5, "zero") == [("zero", "must be >= 0.5")]


def test_within_closed_interval_includes_both_ends():
    obj = SimpleNamespace(lo=0, lo_f=0.0, hi=1, hi_f=1.0, t=True, f=False, mid=0.5, under=-1e-9, over=1.0000001)
    assert within(obj, 0, 1, "lo", "lo_f", "hi", "hi_f", "t", "f", "mid") == []
    assert within(obj, 0, 1, "under", "mid", "over") == [
        ("under", "must be within [0, 1]"), ("over", "must be within [0, 1]")]
    assert within(obj, 0.0, 1.0, "over") == [("over", "must be within [0, 1]")]


def test_within_open_ends():
    obj = SimpleNamespace(zero=0, zero_f=0.0, one=1, one_f=1.0, t=True, f=False, mid=0.25)
    names = ("zero", "zero_f", "one", "one_f", "t", "f", "mid")
    assert within(obj, 0, 1, *names, bounds="(]") == [
        ("zero", "must be within (0, 1]"), ("zero_f", "must be within (0, 1]"), ("f", "must be within (0, 1]")]
    assert within(obj, 0, 1, *names, bounds="[)") == [
        ("one", "must be within [0, 1)"), ("one_f", "must be within [0, 1)"), ("t", "must be within [0, 1)")]
    assert [name for name, _ in within(obj, 0, 1, *names, bounds="()")] == ["zero", "zero_f", "one", "one_f", "t", "f"]
    assert within(obj, 0, 1, "mid", bounds="()") == []
    assert within(obj, 0.5, 2, "mid", bounds="()") == [("mid", "must be within (0.5, 2)")]


def test_helpers_keep_the_order_of_names_and_check_their_arguments():
    obj = SimpleNamespace(a=-1, b=-2, c=5)
    assert positive(obj) == [] and within(obj, 0, 1) == []
    assert positive(obj, "b", "c", "a") == [("b", "must be > 0"), ("a", "must be > 0")]
    with pytest.raises(AttributeError):
        positive(obj, "missing")
    with pytest.raises(ValueError, match="bounds"):
        within(obj, 0, 1, "c", bounds="[0, 1]")


def test_section_validate_messages_reach_the_config_error(tmp_path):
    bad = tmp_path / "bad.yaml"
    for text, message in [
        ("control:\n  window:\n    samples_vy: 1\n", r"control\.window\.samples_vy: must be >= 2$"),
        ("control:\n  route:\n    hysteresis: 1.0\n", r"control\.route\.hysteresis: must be within \[0, 1\)$"),
        ("learning:\n  collect:\n    wander:\n      seek_fraction: 1.5\n",
         r"learning\.collect\.wander\.seek_fraction: must be within \[0, 1\]$"),
        ("sim:\n  vegetation:\n    bush_clear_base_m: -0.1\n", r"sim\.vegetation\.bush_clear_base_m: must be >= 0$"),
        ("sim:\n  physics_hz: 100\n", r"sim\.physics_hz: must be >= 240$"),
        ("perception:\n  memory:\n    dense_intensity: 0\n",
         r"perception\.memory\.dense_intensity: must be within \(0, 1\]$"),
        ("real:\n  max_vy: 0\n", r"real\.max_vy: must be > 0$"),
        ("learning:\n  network:\n    path_points: 0\n", r"learning\.network\.path_points: must be >= 1$"),
        ("learning:\n  network:\n    path_horizon_s: 0\n", r"learning\.network\.path_horizon_s: must be > 0$"),
    ]:
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_config(bad)
