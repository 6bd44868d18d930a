"""Landmarks: which node of a motion-capture skeleton is which point of the body.

A naming scheme of ``data/bvh_skeletons.toml`` (Mixamo, Biovision, SMPL,
Blender ...) is recognised by its patterns, or a ``--map`` file names the
nodes. Landmarks are named like dessin's joints: ``hip_l``, ``knee_l``,
``ankle_l``, ``shoulder_l``, ``elbow_l``, ``wrist_l`` (required, both sides),
``neck``, ``head``, ``head_top``, ``eye_l``, ``clavicle_l``, ``toe_l`` (the
ball of the foot; ``toe_end_l`` when only the foot's End Site is known) and
``hand_l`` (the knuckles). The spine is the chain of nodes from the joint above both
hips up to the neck, whatever its length.
"""

from __future__ import annotations

import functools
import re
import tomllib
from importlib import resources

from dessin.errors import UserError
from dessin.formats.skeleton import Skeleton, read_text

from dessin.model.sides import SIDES
SCHEME_WORDS = ("name", "side", "short")  # a scheme's keys that are not landmarks


@functools.cache
def schemes() -> dict:
    text = resources.files("dessin").joinpath("data/bvh_skeletons.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def required_landmarks(data: dict) -> list[str]:
    return [f"{k}_{s}" if k in data["sided"] else k for k in data["required"] for s in (SIDES if k in data["sided"] else ("",))]


# ---------------------------------------------------------------- matching


def _match_scheme(sk: Skeleton, scheme: dict, data: dict) -> tuple[dict[str, int], dict[str, str]]:
    """(landmark -> node index, landmark -> pattern) for one scheme."""
    strip = re.compile(data["strip"], re.IGNORECASE)
    bare = [strip.sub("", n, count=1) for n in sk.names]
    found, patterns = {}, {}
    for key in scheme:
        if key in SCHEME_WORDS:
            continue
        for s in SIDES if key in data["sided"] else ("",):
            lm = f"{key}_{s}" if s else key
            pat = scheme[key]
            for word in ("side", "short"):
                pat = pat.replace(f"{{{word}}}", scheme.get(word, {}).get(s, ""))
            patterns[lm] = pat
            rx = re.compile(pat, re.IGNORECASE)
            hits = [i for i, n in enumerate(bare) if not sk.end_site[i] and rx.fullmatch(n)]
            if hits:
                found[lm] = hits[0]
    return found, patterns


def match(sk: Skeleton, *, where: str, skeleton_map: dict | None = None) -> tuple[str, dict[str, int]]:
    """``(scheme name, landmark -> node index)``; UserError naming the joints that could not be matched."""
    data = schemes()
    need = required_landmarks(data)
    if skeleton_map is not None:
        nodes = {}
        for lm, name in skeleton_map.items():
            if name not in sk.names:
                raise UserError(f"--map: {lm} = {name!r} is not a node of the file", where=where)
            nodes[lm] = sk.names.index(name)
        missing = [lm for lm in need if lm not in nodes]
        if missing:
            raise UserError(f"--map names no node for {', '.join(missing)}", where=where)
        return "--map", _complete(sk, nodes)
    best = None
    for scheme in data["scheme"]:
        found, patterns = _match_scheme(sk, scheme, data)
        missing = [lm for lm in need if lm not in found]
        score = (-len(missing), len(found))
        if best is None or score > best[0]:
            best = (score, scheme["name"], found, missing, patterns)
    _, name, found, missing, patterns = best
    if missing:
        what = ", ".join(f"{lm} ({patterns[lm]})" for lm in missing)
        raise UserError(
            f"cannot match the joints {what} to any node (closest naming scheme: {name}); "
            "name the file's nodes in a --map FILE.toml (see docs/bvh-import.md)",
            where=where,
        )
    return name, _complete(sk, found)


def only_child(sk: Skeleton, i: int) -> int | None:
    kids = [k for k, p in enumerate(sk.parent) if p == i]
    return kids[0] if len(kids) == 1 else None


def tip(sk: Skeleton, i: int) -> int | None:
    """What lies beyond node ``i``: its End Site, else its only child."""
    ends = [k for k, p in enumerate(sk.parent) if p == i and sk.end_site[k]]
    return ends[0] if ends else only_child(sk, i)


def _complete(sk: Skeleton, nodes: dict[str, int]) -> dict[str, int]:
    """Optional landmarks the names did not give, from the tree: an End Site or only child, a clavicle as the shoulder's parent."""
    nodes = dict(nodes)
    spine = set(_ancestors(sk, spine_top(sk, nodes)))
    for s in SIDES:
        if f"toe_{s}" not in nodes and (k := tip(sk, nodes[f"ankle_{s}"])) is not None:
            nodes[f"toe_end_{s}"] = k
        if f"hand_{s}" not in nodes and (k := tip(sk, nodes[f"wrist_{s}"])) is not None:
            nodes[f"hand_{s}"] = k
        parent = sk.parent[nodes[f"shoulder_{s}"]]
        if f"clavicle_{s}" not in nodes and parent >= 0 and parent not in spine:
            nodes[f"clavicle_{s}"] = parent
    if "head" in nodes and "head_top" not in nodes and (k := tip(sk, nodes["head"])) is not None:
        nodes["head_top"] = k
    return nodes


def _ancestors(sk: Skeleton, i: int) -> list[int]:
    out = []
    while i >= 0:
        out.append(i)
        i = sk.parent[i]
    return out


def _common(sk: Skeleton, a: int, b: int) -> int:
    """The lowest node that both ``a`` and ``b`` hang from."""
    right = set(_ancestors(sk, b))
    return next(i for i in _ancestors(sk, a) if i in right)


def spine_top(sk: Skeleton, nodes: dict[str, int]) -> int:
    """The neck, or for a skeleton without one, the node both arms hang from."""
    return nodes["neck"] if "neck" in nodes else _common(sk, nodes["shoulder_l"], nodes["shoulder_r"])


def spine_chain(sk: Skeleton, nodes: dict[str, int], where: str) -> list[int]:
    """Nodes from the joint above both hips up to the neck (or the node the arms hang from)."""
    base = _common(sk, nodes["hip_l"], nodes["hip_r"])
    top = spine_top(sk, nodes)
    up = _ancestors(sk, top)
    if base not in up:
        raise UserError(f"the spine ({sk.names[top]}) does not hang from the hips' joint {sk.names[base]}", where=where)
    return up[: up.index(base) + 1][::-1]


def load_map(path) -> dict[str, str]:
    """A ``--map`` file: ``[landmarks]`` with ``hip_l = "node name"`` and so on."""
    where = str(path)
    try:
        doc = tomllib.loads(read_text(path))
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"not TOML: {e}", where=where) from None
    table = doc.get("landmarks")
    if not isinstance(table, dict) or not all(isinstance(v, str) for v in table.values()):
        raise UserError('needs a [landmarks] table of node names, e.g. hip_l = "LThigh"', where=where)
    data = schemes()
    known = set(required_landmarks(data)) | {f"{k}_{s}" for k in data["sided"] for s in SIDES} | {"head", "head_top"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise UserError(f"[landmarks]: unknown {', '.join(unknown)} (known: {', '.join(sorted(known))})", where=where)
    return table
