"""Configuration: typed, validated, errors name the file and key."""

from types import SimpleNamespace

import pytest

from spot_vapor.config import ConfigError, load_config
from spot_vapor.core.validation import at_least, non_negative, positive, within


def test_default_config_loads():
    cfg = load_config()
    assert cfg.perception.map_size == 40
    assert cfg.control.command_duration_s <= 0.6


def _differences(code, shipped, path=""):
    """Key paths where two to_dict() trees differ, each with both values."""
    if isinstance(code, dict) and isinstance(shipped, dict):
        return [line for key in sorted(set(code) | set(shipped))
                for line in (_differences(code.get(key, "<missing>"), shipped.get(key, "<missing>"),
                                          f"{path}.{key}" if path else key))]
    return [] if code == shipped else [f"{path}: Config() has {code!r}, configs/default.yaml {shipped!r}"]


def test_the_dataclass_defaults_are_the_shipped_configuration():
    """One source of truth: Config() (what code and tests build) is the shipped recipe, configs/default.yaml."""
    from spot_vapor.config import Config, to_dict

    code, shipped = to_dict(Config()), to_dict(load_config())
    assert code == shipped, "defaults differ from configs/default.yaml:\n  " + "\n  ".join(_differences(code, shipped))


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


@pytest.mark.parametrize("text, message", [
    ("control: [\n", "invalid YAML"),
    ("control:\n  rate_hz: 10\n  rate_hz: 20\n",        # a key given twice: an error naming it and both lines
     r"bad\.yaml: invalid YAML at line 3, column 3: duplicate key 'rate_hz' \(first given at line 2\)"),
    ("seed: 1\nseed: 1\n", "duplicate key 'seed'"),
])
def test_yaml_syntax_error_names_file(tmp_path, text, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_config(bad)


def test_numbers_in_exponent_form_are_numbers(tmp_path):
    from spot_vapor.config import read_yaml

    doc = tmp_path / "numbers.yaml"
    doc.write_text("[1e6, 1.5e3, -2E-3, +3e2, .5e1, 1.0e+2, 1e, e5, '1e6', 12, 1.5]\n")
    assert read_yaml(doc) == [1e6, 1500.0, -0.002, 300.0, 5.0, 100.0, "1e", "e5", "1e6", 12, 1.5]
    doc.write_text("learning:\n  cql:\n    actor_lr: 3e-4\n")
    assert load_config(doc).learning.cql.actor_lr == 3e-4


def test_a_binary_or_non_utf8_file_is_an_error_naming_it(tmp_path):
    for name, data in (("binary.yaml", bytes(range(256))), ("latin1.yaml", "seed: 1  # caf\xe9\n".encode("latin-1"))):
        bad = tmp_path / name
        bad.write_bytes(data)
        with pytest.raises(ConfigError, match=rf"{name}: cannot read file: not UTF-8 text"):
            load_config(bad)


# --- spot_vapor/core/validation.py: the rules the config dataclasses' validate() methods are written with ---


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
        ("learning:\n  batch_size: 0\n", r"learning\.batch_size: must be within \[1, 65536\]$"),
        ("learning:\n  batch_size: -5\n", r"learning\.batch_size: must be within \[1, 65536\]$"),
        ("learning:\n  gamma: 1.5\n", r"learning\.gamma: must be within \[0, 1\)$"),
        ("learning:\n  rewards:\n    lambda2: -40\n", r"learning\.rewards\.lambda2: must be >= 0$"),
        ("learning:\n  cql:\n    cql_target_action_gap: 0\n", r"learning\.cql\.cql_target_action_gap: must be > 0$"),
        ("seed: -1\n", r"seed: must be within \[0, 4294967295\]$"),
        ("perception:\n  memory:\n    max_size_m: 10\n", r"perception\.memory\.max_size_m: must be > 2 x margin_m$"),
    ]:
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_config(bad)


def test_helpers_skip_unset_fields_and_reject_nan():
    obj = SimpleNamespace(unset=None, nan=float("nan"), ok=1.0)
    assert positive(obj, "unset", "ok") == [] and within(obj, 0, 2, "unset") == []
    for rule in (positive(obj, "nan"), non_negative(obj, "nan"), at_least(obj, 1, "nan"), within(obj, 0, 2, "nan")):
        assert [name for name, _ in rule] == ["nan"]


def test_check_flags_names_the_flag_and_the_value():
    from spot_vapor.core.validation import check_flags, seeds

    args = SimpleNamespace(time_limit=-3.0, seed=None, workers=0)
    check_flags(args, seeds(args, "seed"))
    with pytest.raises(ConfigError) as info:
        check_flags(args, positive(args, "time_limit") + at_least(args, 1, "workers"))
    assert str(info.value) == "--time-limit: must be > 0, got -3.0"
