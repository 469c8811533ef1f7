"""World files: every rule of world-format.md, bundled worlds, deterministic expansion and generation, CLI, plots."""

from __future__ import annotations

import copy
import math

import pytest
import yaml

from spot_vapor.cli import main as cli_main
from spot_vapor.config import ConfigError
from spot_vapor.sim.world import (
    DEFAULT_REFLECTIVITY,
    START_CLEARANCE_M,
    WorldError,
    bundled_world_names,
    clear_path_exists,
    count_by_type,
    expand_world,
    load_world,
    parse_world,
    resolve_world,
)
from spot_vapor.sim.worldgen import generate_world, world_to_yaml

BASE = {
    "format": "spot-vapor-world/1",
    "name": "unit-world",
    "description": "test",
    "bounds": {"xmin": -5, "ymin": -12, "xmax": 30, "ymax": 12},
    "start": {"x": 0.0, "y": 0.0, "yaw": 0.0},
    "goal": {"x": 20.0, "y": 0.0, "tolerance": 1.0},
    "time_limit_s": 120,
    "seed": 7,
    "ground": {"friction": 0.9, "reflectivity": 0.08},
    "objects": [
        {"type": "tree", "x": 8.0, "y": 1.2, "radius": 0.25, "height": 6.0},
        {"type": "wall", "x": 5.0, "y": 3.0, "length": 4.0, "thickness": 0.3, "height": 1.5, "yaw": 0.0},
        {"type": "rock", "x": 12.0, "y": -2.0, "radius": 0.5, "height": 0.4},
        {"type": "bush", "x": 9.0, "y": -1.0, "radius": 1.2, "height": 1.1},
    ],
    "patches": [
        {"type": "grass", "polygon": [[2, -3], [12, -3], [12, 3], [2, 3]], "density": 20, "height": [0.4, 1.0]},
        {"type": "vine", "circle": {"x": 15, "y": 0, "radius": 2.5}, "density": 6, "height": [0.3, 0.8]},
        {"type": "tree", "polygon": [[0, 6], [25, 6], [25, 10], [0, 10]], "density": 0.15,
         "radius": [0.12, 0.35], "height": [4, 9]},
    ],
}
SPEC_TEXT = yaml.safe_dump(BASE, sort_keys=False)


def write(tmp_path, data, name="w.yaml"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def mutated(edit):
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def load_error(tmp_path, data) -> WorldError:
    path = write(tmp_path, data)
    with pytest.raises(WorldError) as info:
        load_world(path)
    assert str(path) in str(info.value), "the message must name the file"
    return info.value


# ------------------------------------------------------------------------------------------------ valid files


def test_spec_example_loads_with_types_and_defaults(tmp_path):
    world = load_world(write(tmp_path, BASE))
    assert world.name == "unit-world" and world.seed == 7
    assert world.bounds.xmax == 30.0 and world.goal.tolerance == 1.0
    tree, wall, rock, bush = world.objects
    assert (tree.type, tree.radius, tree.reflectivity) == ("tree", 0.25, DEFAULT_REFLECTIVITY["tree"])
    assert (wall.length, wall.thickness) == (4.0, 0.3)
    assert rock.solid and not bush.solid
    assert world.patches[1].circle == (15.0, 0.0, 2.5)
    assert world.patches[2].radius == (0.12, 0.35)


def test_defaults_apply_when_optional_keys_missing():
    data = {k: BASE[k] for k in ("format", "name", "bounds", "start", "goal")}
    data["goal"] = {"x": 20.0, "y": 0.0}
    world = parse_world(data, "mem.yaml")
    assert world.time_limit_s == 120.0 and world.goal.tolerance == 1.0 and world.seed == 0
    assert world.objects == () and world.patches == () and expand_world(world) == []


def test_reflectivity_override_wins_over_type_default():
    data = mutated(lambda d: (d["objects"][0].update(reflectivity=0.5), d["patches"][0].update(reflectivity=0.1)))
    plants = expand_world(parse_world(data, "mem.yaml"))
    assert plants[0].reflectivity == 0.5
    assert {p.reflectivity for p in plants if p.type == "grass"} == {0.1}
    assert {p.reflectivity for p in plants if p.type == "vine"} == {DEFAULT_REFLECTIVITY["vine"]}


# ------------------------------------------------------------------------------------------------ every error


ERROR_CASES = [
    # (id, edit, key path, expectation fragment)
    ("unknown-top-key", lambda d: d.update(colour="red"), "colour", "unknown key"),
    ("unknown-object-key", lambda d: d["objects"][0].update(colour="red"), "objects[0].colour", "unknown key"),
    ("unknown-patch-key", lambda d: d["patches"][2].update(spacing=1), "patches[2].spacing", "unknown key"),
    ("unknown-goal-key", lambda d: d["goal"].update(z=1), "goal.z", "unknown key"),
    ("format-wrong", lambda d: d.update(format="vapor-world"), "format", "expected 'spot-vapor-world/1'"),
    ("format-v2", lambda d: d.update(format="spot-vapor-world/2"), "format", "unknown format version"),
    ("format-missing", lambda d: d.pop("format"), "format", "required key is missing"),
    ("name-missing", lambda d: d.pop("name"), "name", "required key is missing"),
    ("bounds-missing", lambda d: d.pop("bounds"), "bounds", "required key is missing"),
    ("start-missing", lambda d: d.pop("start"), "start", "required key is missing"),
    ("goal-missing", lambda d: d.pop("goal"), "goal", "required key is missing"),
    ("goal-x-missing", lambda d: d["goal"].pop("x"), "goal.x", "required key is missing"),
    ("bounds-key-missing", lambda d: d["bounds"].pop("ymax"), "bounds.ymax", "required key is missing"),
    ("object-type-missing", lambda d: d["objects"][1].pop("type"), "objects[1].type", "required key is missing"),
    ("object-type-unknown", lambda d: d["objects"][1].update(type="cactus"), "objects[1].type", "expected one of"),
    ("tree-radius-missing", lambda d: d["objects"][0].pop("radius"), "objects[0].radius", "required key is missing"),
    ("wall-length-missing", lambda d: d["objects"][1].pop("length"), "objects[1].length", "required key is missing"),
    ("patch-density-missing", lambda d: d["patches"][2].pop("density"), "patches[2].density", "required key"),
    ("patch-no-region", lambda d: d["patches"][0].pop("polygon"), "patches[0]", "exactly one region"),
    ("patch-two-regions", lambda d: d["patches"][1].update(polygon=[[0, 0], [1, 0], [0, 1]]), "patches[1]",
     "got both"),
    ("polygon-2-points", lambda d: d["patches"][0].update(polygon=[[0, 0], [1, 1]]), "patches[0].polygon",
     "at least 3"),
    ("polygon-bad-point", lambda d: d["patches"][0].update(polygon=[[0, 0], [1, 1], [2]]), "patches[0].polygon[2]",
     "expected a point"),
    ("polygon-collinear", lambda d: d["patches"][0].update(polygon=[[0, 0], [1, 1], [2, 2]]), "patches[0].polygon",
     "non-zero area"),
    ("density-negative", lambda d: d["patches"][2].update(density=-0.1), "patches[2].density", ">= 0"),
    ("radius-negative", lambda d: d["objects"][0].update(radius=-0.25), "objects[0].radius", "positive"),
    ("height-zero", lambda d: d["objects"][2].update(height=0), "objects[2].height", "positive"),
    ("wall-thickness-negative", lambda d: d["objects"][1].update(thickness=-1), "objects[1].thickness", "positive"),
    ("circle-radius-negative", lambda d: d["patches"][1]["circle"].update(radius=-2), "patches[1].circle.radius",
     "positive"),
    ("patch-height-reversed", lambda d: d["patches"][0].update(height=[1.0, 0.4]), "patches[0].height",
     "min <= max"),
    ("patch-height-negative", lambda d: d["patches"][0].update(height=[-1.0, 0.4]), "patches[0].height[0]",
     "positive"),
    ("tolerance-negative", lambda d: d["goal"].update(tolerance=-1), "goal.tolerance", "positive"),
    ("reflectivity-above-1", lambda d: d["objects"][0].update(reflectivity=1.5), "objects[0].reflectivity", "[0, 1]"),
    ("not-a-number", lambda d: d["start"].update(x="left"), "start.x", "expected a number"),
    ("start-outside", lambda d: d["start"].update(x=-6.0), "start", "outside bounds"),
    ("goal-outside", lambda d: d["goal"].update(y=13.0), "goal", "outside bounds"),
    ("bounds-inverted", lambda d: d["bounds"].update(xmax=-6), "bounds.xmax", "xmax > xmin"),
    ("start-in-tree", lambda d: d["objects"][0].update(x=0.3, y=0.0), "start", "objects[0]"),
    ("start-by-wall", lambda d: d["objects"][1].update(x=0.0, y=0.5), "start", "objects[1]"),
    ("name-uppercase", lambda d: d.update(name="Scenario_2"), "name", "[a-z0-9-]+"),
    ("seed-negative", lambda d: d.update(seed=-1), "seed", "integer >= 0"),
    ("seed-float", lambda d: d.update(seed=1.5), "seed", "integer >= 0"),
    ("objects-not-list", lambda d: d.update(objects={"type": "tree"}), "objects", "expected a list"),
    ("wall-patch", lambda d: d["patches"][0].update(type="wall"), "patches[0].type", "expected one of"),
    ("density-huge", lambda d: d["patches"][0].update(density=1e6), "patches[0].density",
     "expected at most 50000 plants in the whole world"),
    ("trees-too-many", lambda d: d["patches"][1].update(type="tree", density=200.0), "patches[1].density",
     "expected at most 2000 trees and rocks"),
    ("bounds-huge", lambda d: d["bounds"].update(xmax=1e6), "bounds", "expected at most 500 m on a side"),
]


@pytest.mark.parametrize("edit,key,expected", [c[1:] for c in ERROR_CASES], ids=[c[0] for c in ERROR_CASES])
def test_invalid_world_names_file_key_and_expectation(tmp_path, edit, key, expected):
    error = load_error(tmp_path, mutated(edit))
    assert error.key == key, str(error)
    assert f": {key}: " in str(error)
    assert expected in error.problem, str(error)


def test_format_v2_message_explains_versions(tmp_path):
    error = load_error(tmp_path, mutated(lambda d: d.update(format="spot-vapor-world/2")))
    assert "'spot-vapor-world/2'" in str(error) and "'spot-vapor-world/1'" in str(error)


def test_newer_format_reports_the_version_before_unknown_keys(tmp_path):
    error = load_error(tmp_path, mutated(lambda d: d.update(format="spot-vapor-world/2", terrain="hills")))
    assert error.key == "format"


def test_yaml_syntax_error_gives_line(tmp_path):
    text = SPEC_TEXT.replace("name: unit-world", "name: [unit-world")
    path = write(tmp_path, text)
    with pytest.raises(WorldError, match=r"invalid YAML at line \d+") as info:
        load_world(path)
    assert str(path) in str(info.value)


def test_a_binary_world_file_and_a_key_given_twice_are_errors_naming_the_file(tmp_path, capsys):
    bad = tmp_path / "world.yaml"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    assert cli_main(["world", "check", str(bad)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {bad}: cannot read world file: not UTF-8 text")
    bad.write_text(yaml.safe_dump(BASE) + "name: twice\n")
    assert cli_main(["world", "check", str(bad)]) == 2
    assert "duplicate key 'name'" in capsys.readouterr().err


def test_empty_and_non_mapping_files_are_errors(tmp_path):
    with pytest.raises(WorldError, match="empty"):
        load_world(write(tmp_path, ""))
    with pytest.raises(WorldError, match="expected a world mapping"):
        load_world(write(tmp_path, "- 1\n- 2\n"))


def test_world_error_is_a_config_error_and_missing_file(tmp_path):
    assert issubclass(WorldError, ConfigError)
    with pytest.raises(WorldError, match="no such world file"):
        load_world(tmp_path / "nope.yaml")


def test_start_clearance_is_about_robot_size():
    # A tree whose bark is 0.5 m from the start is fine; 0.4 m is not.
    ok = mutated(lambda d: d["objects"][0].update(x=0.75, y=0.0, radius=0.25))
    parse_world(ok, "mem.yaml")
    bad = mutated(lambda d: d["objects"][0].update(x=0.65, y=0.0, radius=0.25))
    with pytest.raises(WorldError):
        parse_world(bad, "mem.yaml")
    # Pliable vegetation may surround the start.
    parse_world(mutated(lambda d: d["objects"][3].update(x=0.0, y=0.0)), "mem.yaml")


# ------------------------------------------------------------------------------------------------ expansion


def test_expansion_is_deterministic_and_follows_the_patches():
    world = parse_world(BASE, "mem.yaml")
    plants = expand_world(world)
    assert plants == expand_world(parse_world(copy.deepcopy(BASE), "again.yaml"))
    assert plants[:4] == list(world.objects)
    counts = count_by_type(plants)
    assert counts["grass"] == 1200                      # density 20 over 60 m^2
    assert counts["vine"] == round(6 * math.pi * 2.5**2)
    assert counts["tree"] == 1 + round(0.15 * 100)
    grass = [p for p in plants if p.type == "grass"]
    assert all(2 <= p.x <= 12 and -3 <= p.y <= 3 and 0.4 <= p.height <= 1.0 for p in grass)
    assert all(p.radius == pytest.approx(0.01) for p in grass)
    vines = [p for p in plants if p.type == "vine"]
    assert all(math.hypot(p.x - 15, p.y) <= 2.5 and p.radius == pytest.approx(0.008) for p in vines)
    trees = [p for p in plants[4:] if p.type == "tree"]
    assert all(0.12 <= p.radius <= 0.35 and 4 <= p.height <= 9 and 6 <= p.y <= 10 for p in trees)
    for i, a in enumerate(trees):                       # patch trees do not grow into each other
        for b in trees[i + 1:]:
            assert math.hypot(a.x - b.x, a.y - b.y) >= a.radius + b.radius


def test_different_seed_gives_different_plants():
    a = expand_world(parse_world(BASE, "a.yaml"))
    b = expand_world(parse_world(mutated(lambda d: d.update(seed=8)), "b.yaml"))
    assert len(a) == len(b) and a != b


def test_editing_one_patch_leaves_the_others_in_place():
    a = expand_world(parse_world(BASE, "a.yaml"))
    b = expand_world(parse_world(mutated(lambda d: d["patches"][0].update(density=5)), "b.yaml"))
    assert [p for p in a if p.type == "vine"] == [p for p in b if p.type == "vine"]


def test_default_bush_and_tree_radius_ranges():
    data = mutated(lambda d: (d["patches"][2].pop("radius"), d["patches"].append(
        {"type": "bush", "circle": {"x": 20, "y": -6, "radius": 3}, "density": 1, "height": [0.8, 1.2]})))
    plants = expand_world(parse_world(data, "mem.yaml"))
    bushes = [p for p in plants[4:] if p.type == "bush"]
    trees = [p for p in plants[4:] if p.type == "tree"]
    assert bushes and all(0.3 <= p.radius <= 0.7 for p in bushes)
    assert trees and all(0.12 <= p.radius <= 0.35 for p in trees)


def test_tree_patch_over_the_start_leaves_the_start_clear():
    data = mutated(lambda d: d["patches"].append(
        {"type": "tree", "circle": {"x": 0, "y": 0, "radius": 3}, "density": 1.0, "height": [4, 8]}))
    world = parse_world(data, "mem.yaml")
    trees = [p for p in expand_world(world)[4:] if p.type == "tree" and math.hypot(p.x, p.y) < 3.5]
    assert len(trees) > 5
    assert all(p.distance_to(0.0, 0.0) >= START_CLEARANCE_M for p in trees)


# ------------------------------------------------------------------------------------------------ bundled worlds


SCENARIOS = ("scenario1", "scenario2", "scenario3", "scenario4")
EXPECTED_BUNDLED = SCENARIOS + ("open", "few-trees", "demo", "test-tree-ahead", "test-grass", "test-bush",
                                "test-vine", "test-bare")


@pytest.mark.parametrize("name", EXPECTED_BUNDLED)
def test_bundled_world_loads_and_keeps_start_clear(name):
    assert name in bundled_world_names()
    world = load_world(name)
    assert world.name == name and resolve_world(name).name == f"{name}.yaml"
    plants = expand_world(world)
    assert all(p.distance_to(world.start.x, world.start.y) >= START_CLEARANCE_M for p in plants if p.solid)
    assert len(plants) < 4000, "keep stem counts realistic but not absurd"


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenarios_match_the_paper_setup(name):
    world = load_world(name)
    assert 15.0 <= world.start_goal_distance <= 20.0
    assert 90.0 <= world.time_limit_s <= 120.0
    counts = count_by_type(expand_world(world))
    assert counts.get("tree", 0) >= 5
    wanted = {"scenario1": ("bush",), "scenario2": ("bush", "grass"), "scenario3": ("grass", "bush"),
              "scenario4": ("grass", "vine", "wall")}[name]
    assert all(counts.get(kind, 0) > 0 for kind in wanted)


@pytest.mark.parametrize("name", EXPECTED_BUNDLED)
def test_bundled_world_has_a_collision_free_route(name):
    world = load_world(name)
    assert clear_path_exists(world, clearance=0.35)   # Spot's half width plus a margin


def test_scenario_passages_are_narrow_and_scenario2_has_a_detour():
    shrubs_block = {"tree", "wall", "rock", "bush"}
    for name in ("scenario1", "scenario3"):
        world = load_world(name)
        plants = expand_world(world)
        # A shrub-free route exists for Spot, but only through passages narrower than 1.4 m.
        assert clear_path_exists(world, plants, clearance=0.45, blocking=shrubs_block, cell=0.05)
        assert not clear_path_exists(world, plants, clearance=0.7, blocking=shrubs_block, cell=0.05)
    world = load_world("scenario2")
    assert clear_path_exists(world, clearance=0.6, blocking=shrubs_block)   # round the thicket


def test_blocked_world_has_no_clear_path():
    wall = {"type": "wall", "x": 10, "y": 0, "length": 30, "thickness": 0.3, "height": 1, "yaw": 1.5707963}
    world = parse_world(mutated(lambda d: d["objects"].append(wall)), "mem.yaml")
    assert not clear_path_exists(world)


def test_small_test_worlds_are_small_and_as_described():
    for name in ("test-tree-ahead", "test-grass", "test-bush", "test-vine", "test-bare"):
        b = load_world(name).bounds
        assert b.width <= 14 and b.height <= 10
    tree = load_world("test-tree-ahead").objects[0]
    assert (tree.type, tree.x, tree.y) == ("tree", 2.0, 0.0)
    vines = expand_world(load_world("test-vine"))
    assert any(math.hypot(p.x, p.y) < 0.5 for p in vines)
    assert expand_world(load_world("test-bare")) == []
    assert load_world("open").start_goal_distance == 8.0


def test_resolve_world_accepts_paths_and_rejects_unknown_names(tmp_path):
    path = write(tmp_path, BASE)
    assert resolve_world(str(path)) == path
    with pytest.raises(WorldError, match="bundled"):
        resolve_world("no-such-world")


# ------------------------------------------------------------------------------------------------ generation


def test_generated_world_same_seed_same_bytes_and_round_trips():
    text = world_to_yaml(generate_world(12))
    assert text == world_to_yaml(generate_world(12))
    assert text.startswith("format: spot-vapor-world/1\n")
    world = generate_world(12)
    assert parse_world(yaml.safe_load(text), "gen.yaml") == world


def test_generated_worlds_differ_load_and_keep_solids_off_the_start(tmp_path):
    texts = set()
    for seed in range(25):
        text = world_to_yaml(generate_world(seed))
        texts.add(text)
        world = load_world(write(tmp_path, text, f"gen-{seed}.yaml"))
        assert 10.0 <= world.start_goal_distance <= 25.0 + 1e-6
        plants = expand_world(world)
        assert all(p.distance_to(world.start.x, world.start.y) >= START_CLEARANCE_M for p in plants if p.solid)
        assert world.patches, "training worlds always carry vegetation"
        assert clear_path_exists(world, plants)
    assert len(texts) == 25
    kinds = set()
    for seed in range(25):
        kinds |= {p.type for p in generate_world(seed).patches} | {o.type for o in generate_world(seed).objects}
    assert {"grass", "bush", "vine", "tree", "rock", "wall"} <= kinds


def test_world_to_yaml_round_trips_a_hand_written_world():
    world = parse_world(mutated(lambda d: d["objects"][2].update(reflectivity=0.3)), "mem.yaml")
    assert parse_world(yaml.safe_load(world_to_yaml(world)), "again.yaml") == world


def test_generate_rejects_negative_seed():
    with pytest.raises(ValueError):
        generate_world(-1)


# ------------------------------------------------------------------------------------------------ CLI and plots


def test_world_check_prints_summary_and_exits_zero(capsys):
    assert cli_main(["world", "check", "scenario2"]) == 0
    out = capsys.readouterr().out
    assert "scenario2" in out and "distance 18.00 m" in out and "bush" in out and "solids:" in out


def test_world_check_warns_when_solids_close_every_route(tmp_path, capsys):
    wall = {"type": "wall", "x": 10, "y": 0, "length": 30, "thickness": 0.3, "height": 1, "yaw": 1.5707963}
    path = write(tmp_path, mutated(lambda d: d["objects"].append(wall)))
    assert cli_main(["world", "check", str(path)]) == 0      # valid file, but not drivable
    assert "WARNING: solids close every route" in capsys.readouterr().out


def test_world_check_bad_file_prints_error_and_exits_two(tmp_path, capsys):
    path = write(tmp_path, mutated(lambda d: d["patches"][2].update(density=-1)))
    assert cli_main(["world", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "patches[2].density" in err and str(path) in err


def test_world_generate_stdout_and_out_file(tmp_path, capsys):
    assert cli_main(["world", "generate", "--seed", "3"]) == 0
    stdout_text = capsys.readouterr().out
    out = tmp_path / "g.yaml"
    assert cli_main(["world", "generate", "--seed", "3", "--out", str(out)]) == 0
    assert out.read_text() == stdout_text == world_to_yaml(generate_world(3))
    assert cli_main(["world", "check", str(out)]) == 0


def test_world_check_plot_writes_png(tmp_path):
    png = tmp_path / "s4.png"
    assert cli_main(["world", "check", "scenario4", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_draw_world_on_given_axes_with_legend():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spot_vapor.sim.worldplot import draw_world

    world = load_world("demo")
    fig, ax = plt.subplots()
    try:
        draw_world(ax, world)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert {"grass", "bush", "vine", "tree", "start"} <= set(labels)
        assert ax.get_aspect() == 1.0
        x0, x1 = ax.get_xlim()
        assert x0 < world.bounds.xmin and x1 > world.bounds.xmax
    finally:
        plt.close(fig)
