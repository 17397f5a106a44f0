"""Read the blueprint a .rrd carries (its last blueprint store) and check it against the recording."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path

CONTAINER_KINDS = {1: "tabs", 2: "horizontal", 3: "vertical", 4: "grid"}


@dataclass(frozen=True)
class View:
    id: str  # "view/<uuid>", as containers list it
    kind: str  # TimeSeries | 3D | TextLog
    name: str
    origin: str
    query: str  # entity-path expressions, one a line ("$origin/**" unless the view lists its contents)
    y_range: tuple[float, float] | None


@dataclass(frozen=True)
class Container:
    id: str
    kind: str
    name: str | None
    contents: tuple[str, ...]


@dataclass(frozen=True)
class Blueprint:
    views: dict[str, View]
    containers: dict[str, Container]
    root: str  # id of the viewport's root container


def _first(batch, suffix: str):
    names = [n for n in batch.schema.names if n.endswith(suffix)]
    if not names:
        return None
    value = batch.column(names[0]).to_pylist()[0]
    return value[0] if isinstance(value, list) and len(value) == 1 else value


def _query(q: object) -> str:
    return "\n".join(map(str, q)) if isinstance(q, list) else str(q)


def read_blueprint(path: Path) -> Blueprint:
    """The last blueprint store of the file (the one sent last is the active one)."""
    import uuid

    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    stores = reader.blueprints()
    assert stores, f"{path} carries no blueprint"
    fields: dict[str, dict[str, object]] = {}
    for chunk in reader.stream(store=stores[-1]).collect().stream():
        batch = chunk.to_record_batch()
        e = str(chunk.entity_path).lstrip("/")
        d = fields.setdefault(e, {})
        for suffix in ("class_identifier", "ViewBlueprint:display_name", "space_origin", "ViewContents:query",
                       "container_kind", "ContainerBlueprint:display_name", "ContainerBlueprint:contents",
                       "root_container", "ScalarAxis:range"):
            v = _first(batch, suffix)
            if v is not None:
                d[suffix] = v
    views, containers, root = {}, {}, None
    for e, d in fields.items():
        if e.startswith("view/") and e.count("/") == 1:
            contents = fields.get(f"{e}/ViewContents", {})
            axis = fields.get(f"{e}/ScalarAxis", {}).get("ScalarAxis:range")
            views[e] = View(e, str(d["class_identifier"]), str(d.get("ViewBlueprint:display_name")),
                            str(d["space_origin"]), _query(contents.get("ViewContents:query", "$origin/**")),
                            tuple(axis) if axis else None)
        elif e.startswith("container/"):
            containers[e] = Container(e, CONTAINER_KINDS[int(d["container_kind"])],
                                      d.get("ContainerBlueprint:display_name"),
                                      tuple(d.get("ContainerBlueprint:contents") or ()))
        elif e == "viewport":
            root = f"container/{uuid.UUID(bytes=bytes(d['root_container']))}"
    assert root in containers, f"{path}: the viewport's root container {root} is not in the blueprint"
    return Blueprint(views, containers, root)


def temporal_rows(path: Path) -> Counter:
    """Rows logged on a timeline (static rows left out) per entity path."""
    from rerun.chunk import RrdReader

    rows: Counter = Counter()
    for chunk in RrdReader(str(path)).stream().collect().stream():
        if not chunk.is_static:
            rows[str(chunk.entity_path)] += chunk.num_rows
    return rows


def check_layout(bp: Blueprint) -> dict[str, list[str]]:
    """Every view and container sits in exactly one container, every tab has a name; returns
    {tab name: [view names, depth first]} of the right-hand Tabs."""
    refs = Counter(c for k in bp.containers.values() for c in k.contents)
    placed = set(refs)
    assert {k: n for k, n in refs.items() if n > 1} == {}, "a view or container sits in two places"
    assert set(bp.views) <= placed, "a view in the blueprint is in no container"
    assert set(bp.containers) - {bp.root} <= placed

    def views_under(cid: str) -> list[str]:
        out = []
        for c in bp.containers[cid].contents:
            out += [bp.views[c].name] if c in bp.views else views_under(c)
        return out

    tabs = [k for k in bp.containers.values() if k.kind == "tabs"]
    assert len(tabs) == 1
    out = {}
    for c in tabs[0].contents:
        name = bp.containers[c].name if c in bp.containers else bp.views[c].name
        assert name, f"tab {c} has no name (the viewer shows 'Tab container')"
        out[name] = views_under(c) if c in bp.containers else [name]
    return out


def views_without_data(path: Path) -> list[str]:
    """Views of the file's blueprint whose entities (origin and below) hold no row on a timeline."""
    bp = read_blueprint(path)
    if bp.containers[bp.root].kind == "tabs":  # a fleet recording (a tab per vehicle, each with its own Tabs)
        fleet_tabs(bp)
    else:
        check_layout(bp)
    rows = temporal_rows(path)
    empty = []
    for v in bp.views.values():
        n = sum(view_rows(v, rows).values())
        if n == 0:
            empty.append(f"{v.name} ({v.origin})")
    return empty


# --- fleet recordings: a Tabs root (Fleet, then a tab per vehicle), views with explicit contents ------
def query_exprs(v: View) -> list[str]:
    """The view's entity-path expressions with $origin filled in ("$origin/**" for the default)."""
    return [e.replace("$origin", v.origin.rstrip("/") or "/") for e in v.query.splitlines()]


def view_rows(v: View, rows: Counter) -> dict[str, int]:
    """Temporal rows of every entity the view shows ("path/**": the path and below; else the path alone)."""
    out = {}
    for expr in query_exprs(v):
        assert not expr.startswith("-"), f"{v.name}: exclusions are not read here"
        base, tree = (expr[:-3], True) if expr.endswith("/**") else (expr, False)
        for e, n in rows.items():
            if e == base or (tree and e.startswith(base.rstrip("/") + "/")):
                out[e] = n
    return out


def fleet_tabs(bp: Blueprint) -> dict[str, list[View]]:
    """The fleet blueprint's top tabs (the viewport's root is a Tabs container) and the views under each;
    every view and container sits in exactly one place."""
    refs = Counter(c for k in bp.containers.values() for c in k.contents)
    assert {k: n for k, n in refs.items() if n > 1} == {}, "a view or container sits in two places"
    assert set(bp.views) <= set(refs), "a view in the blueprint is in no container"
    root = bp.containers[bp.root]
    assert root.kind == "tabs", root

    def views_under(cid: str) -> list[View]:
        if cid in bp.views:
            return [bp.views[cid]]
        return [v for c in bp.containers[cid].contents for v in views_under(c)]

    out = {}
    for c in root.contents:
        name = bp.containers[c].name if c in bp.containers else bp.views[c].name
        assert name, f"tab {c} has no name"
        out[name] = views_under(c)
    return out
