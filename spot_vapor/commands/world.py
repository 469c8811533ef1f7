"""`spot-vapor world check FILE [--plot out.png]` and `spot-vapor world generate --seed N [--out FILE]`.

check: load and validate a world file (or a bundled name such as ``scenario2``), print a summary, exit 0; a bad
file prints ``error: <message>`` (file, key path, what was expected) and exits 2.
generate: write a procedural training world in the same format; stdout when no --out, else an atomic write.
"""

from __future__ import annotations

import sys

from spot_vapor.core.atomic import write_text_atomic

MANY_STEMS = 5000   # above this, `check` warns: realistic proxies rarely need more


def add_arguments(parser):
    sub = parser.add_subparsers(dest="world_command", metavar="ACTION", required=True)
    check = sub.add_parser("check", help="validate a world file and print a summary",
                           description="Validate a world file (or bundled world name) and print a summary.")
    check.add_argument("world", help="world file, or a bundled name (e.g. scenario2, demo, open)")
    check.add_argument("--plot", metavar="PNG", help="also write a top-view picture of the world")
    gen = sub.add_parser("generate", help="write a procedural training world",
                         description="Write a procedural training world (spot-vapor-world/1) from a seed.")
    gen.add_argument("--seed", type=int, required=True, help="world seed (>= 0); same seed, same bytes")
    gen.add_argument("--out", metavar="FILE", help="write here (atomically) instead of stdout")


def summarise(world, plants) -> str:
    from spot_vapor.sim.world import clear_path_exists, count_by_type

    b = world.bounds
    counts = count_by_type(plants)
    solids = sum(1 for p in plants if p.solid)
    lines = [
        f"world:     {world.name}  ({world.source})",
        f"about:     {world.description}" if world.description else None,
        f"bounds:    x [{b.xmin:g}, {b.xmax:g}]  y [{b.ymin:g}, {b.ymax:g}]  ({b.width:g} x {b.height:g} m)",
        f"start:     ({world.start.x:g}, {world.start.y:g})  yaw {world.start.yaw:g} rad",
        f"goal:      ({world.goal.x:g}, {world.goal.y:g})  tolerance {world.goal.tolerance:g} m"
        f"  distance {world.start_goal_distance:.2f} m",
        f"time:      {world.time_limit_s:g} s   seed {world.seed}",
        f"objects:   {len(world.objects)} placed, {len(world.patches)} patches",
        "plants:    " + (", ".join(f"{k} {n}" for k, n in counts.items()) if counts else "none"),
        f"solids:    {solids}",
        "route:     " + ("a collision-free route exists for Spot (0.35 m clearance from solids)"
                         if clear_path_exists(world, plants) else
                         "WARNING: solids close every route from start to goal (0.35 m clearance)"),
    ]
    for i, patch in enumerate(world.patches):
        region = "circle" if patch.circle is not None else f"polygon of {len(patch.polygon)}"
        lines.append(f"patch {i}:   {patch.type}, {region}, {patch.area:.1f} m^2 at {patch.density:g}/m^2, "
                     f"height {patch.height[0]:g}-{patch.height[1]:g} m")
    stems = counts.get("grass", 0) + counts.get("vine", 0)
    if stems > MANY_STEMS:
        lines.append(f"warning:   {stems} grass/vine stems is a lot; lower the densities if the simulator is slow")
    return "\n".join(line for line in lines if line is not None)


def _write_atomic(path: str, text: str) -> None:
    write_text_atomic(path, text)


def main(args) -> int:
    from spot_vapor.sim.world import WorldError, expand_world, load_world

    if args.world_command == "check":
        world = load_world(args.world)   # WorldError -> "error: ..." and exit 2 (cli.py)
        plants = expand_world(world)
        print(summarise(world, plants))
        if args.plot:
            from spot_vapor.sim.worldplot import save_world_png

            save_world_png(world, args.plot, plants)
            print(f"plot:      {args.plot}")
        return 0

    from spot_vapor.sim.worldgen import generate_world, world_to_yaml

    if args.seed < 0:
        raise WorldError("--seed", "", f"expected an integer >= 0, got {args.seed}")
    text = world_to_yaml(generate_world(args.seed))
    if args.out:
        _write_atomic(args.out, text)
        print(f"wrote {args.out}", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0
