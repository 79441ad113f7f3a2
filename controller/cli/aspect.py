"""``viper aspect RECIPE``: the entity-based aspect graph of a recipe (seed 001 sec. 3.4).

Prints the nodes (viewing domains on the viewing sphere) with the entities visible from
each, as seed 001 Tables I-II, the adjacency between nodes and the candidate entity groups
for one setting; ``--json`` prints the same as JSON; ``-o aspect.png`` draws the domains
on the viewing sphere (azimuth / elevation map). Exit codes: 0 done, 2 bad input, 1 the
graph cannot be built (e.g. no entity is visible from anywhere).
"""
from __future__ import annotations

import json
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("aspect", help="entity-based aspect graph of a recipe (viewing domains)",
                              description=__doc__)
    p.add_argument("recipe", help="recipe file (config/recipes/*.yaml) with a part mesh")
    p.add_argument("--json", action="store_true", help="print the graph as JSON")
    p.add_argument("-o", "--output", help="write a picture of the domains on the viewing sphere (.png)")
    p.add_argument("--radius", type=float, default=None,
                   help="viewing-sphere radius in mm (default: twice the part's bounding-sphere radius)")
    p.add_argument("--space", action="store_true",
                   help="viewpoints in space (the box of half-size --radius) instead of on the sphere; slower")
    p.set_defaults(func=run)


def run(args) -> int:
    from controller.recipe import load_recipe
    from drivers.errors import ConfigError
    from planner.aspect_graph import AspectGraphError, aspect_graph_from_recipe
    from planner.mesh import MeshError

    try:
        recipe = load_recipe(args.recipe)
        if args.radius is not None and not args.radius > 0:
            raise ValueError(f"--radius: must be > 0 mm, got {args.radius}")
        graph = aspect_graph_from_recipe(recipe, radius=args.radius, space=bool(getattr(args, "space", False)))
    except ConfigError as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return 2
    except (AspectGraphError, MeshError) as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return 1
    except ValueError as exc:
        print(f"viper: {exc}", file=sys.stderr)
        return 2
    if args.output:
        try:
            draw(graph, args.output, title=f"{recipe.name}: entity-based aspect graph")
        except OSError as exc:
            print(f"viper: cannot write {args.output}: {exc.strerror or exc}", file=sys.stderr)
            return 2
    if args.json:
        d = graph.as_dict()
        d["recipe"] = recipe.name
        if args.output:
            d["picture"] = args.output
        print(json.dumps(d, indent=2))
        return 0
    print(format_table(graph, recipe.name))
    if args.output:
        print(f"picture: {args.output}")
    return 0


def format_table(graph, name: str = "") -> str:
    from planner.aspect_graph import candidate_groups
    rows = graph.table()
    w = max(4, max(len(str(n)) for n, _ in rows))
    where = (f"in the box of half-size {graph.radius:.0f} mm" if graph.space else
             f"on a viewing sphere of radius {graph.radius:.0f} mm")
    lines = [f"entity-based aspect graph of {name}: {len(graph.domains)} nodes, {len(graph.adjacency)} adjacent "
             f"pairs ({len(graph.planes)} partition planes, {graph.n_cells} cells) {where}", "",
             f"{'Node':<{w}}  {'share':>6}  Visibility"]
    for d, (n, vis) in zip(graph.domains, rows):
        lines.append(f"{n:<{w}}  {100 * d.area_fraction:5.1f}%  {vis}")
    lines.append("")
    adj: dict = {}
    for i, j in graph.adjacency:
        adj.setdefault(i, []).append(j)
        adj.setdefault(j, []).append(i)
    lines.append("adjacent nodes:")
    for d in graph.domains:
        lines.append(f"  {d.index + 1}: {', '.join(str(j + 1) for j in sorted(adj.get(d.index, []))) or '-'}")
    lines.append("")
    lines.append("candidate groups (entities sharing a domain):")
    for g in candidate_groups(graph):
        lines.append(f"  {', '.join(g)}")
    if graph.never_visible:
        lines.append(f"never visible from this sphere: {', '.join(graph.never_visible)}")
    return "\n".join(lines)


def draw(graph, path: str, title: str = "", n_az: int = 360, n_el: int = 180) -> None:
    """Azimuth/elevation map of the viewing sphere coloured by domain, nodes labelled."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    az = np.linspace(-np.pi, np.pi, n_az)
    el = np.linspace(-np.pi / 2, np.pi / 2, n_el)
    AZ, EL = np.meshgrid(az, el)
    U = np.stack([np.cos(EL) * np.cos(AZ), np.cos(EL) * np.sin(AZ), np.sin(EL)], -1).reshape(-1, 3)
    dom = graph.domain_of(graph.centre + graph.radius * U).reshape(EL.shape)
    fig, ax = plt.subplots(figsize=(12, 5.5))
    cmap = plt.get_cmap("tab20", max(1, len(graph.domains)))
    ax.pcolormesh(np.degrees(az), np.degrees(el), np.ma.masked_less(dom, 0), cmap=cmap, shading="auto",
                  vmin=-0.5, vmax=len(graph.domains) - 0.5)
    for d in graph.domains:
        m = dom == d.index
        if not m.any():
            continue
        # label at the grid point deepest inside the domain (farthest from other domains)
        from scipy.ndimage import distance_transform_edt
        dist = distance_transform_edt(m)
        k = np.unravel_index(np.argmax(dist), dist.shape)
        ax.text(np.degrees(az[k[1]]), np.degrees(el[k[0]]), str(d.index + 1), ha="center", va="center",
                fontsize=8, weight="bold")
    ax.set_xlabel("azimuth (deg, from +x toward +y)")
    ax.set_ylabel("elevation (deg, toward +z)")
    ax.set_title(title)
    import textwrap
    text = "\n".join(textwrap.fill(f"{n}: {v}", 48, subsequent_indent="    ") for n, v in graph.table())
    fig.text(0.80, 0.5, text, fontsize=6, va="center", ha="left", family="monospace")
    fig.subplots_adjust(left=0.06, right=0.78)
    fig.savefig(path, dpi=120)
    plt.close(fig)
