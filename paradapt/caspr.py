"""Import of CASPR model files (github darwinlau/CASPR, ``data/model_config/models/SCDM``).

What is understood (and only that; anything else is refused naming the element and
its line):

* ``bodies.xml``: ``bodies_system/links`` (or a top-level ``links``, CASPR's older
  layout) with exactly one ``link_rigid`` whose ``joint``
  type is ``PLANAR_XY`` (q = x, y, θ: the project's ``xyth``; gravity along the base's −z
  is normal to the plane) or ``SPATIAL_EULER_XYZ`` (q = x, y, z, α, β, γ: ``xyz``; the
  home orientation R₀ = Rx(α) Ry(β) Rz(γ) becomes the rotation vector of R₀, and the
  task orientation is the rotation vector about it); ``physical`` mass, ``com_location``,
  ``inertia`` (``ref="com"``); ``q_initial`` is the home pose, translated by the
  ``parent`` ``location`` (where the joint sits in the base frame); ``q_min``/``q_max`` give
  the workspace box (default: home ± a quarter of the frame size, inside the anchors'
  extent or on home's side of an anchor plane; orientation ±0.35 rad).
* ``cables.xml``: the cable set named by ``--cable-set`` or ``default_cable_set``; each
  ``cable_ideal`` with ``force_min``/``force_max`` and two ``attachment`` elements (link 0:
  the base anchor; link 1: the platform point, relative to the joint or, with
  ``attachment_reference="com"``, to the centre of mass).
* CASPR's gravity is g = 9.81 m/s² along −z of the base frame.

Every base anchor coordinate becomes an uncertain parameter ``a<k><axis>`` (the
default the project's format needs a choice for); the drum radius is 0.03 m (CASPR has
none).
"""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from control.robots.described import (
    ActuatorDesc,
    CableDesc,
    KinParam,
    RobotDescription,
)

G_CASPR = 9.81
DRUM_RADIUS_M = 0.03


class CasprError(ValueError):
    """A CASPR file this importer cannot represent; names the element and line."""


@dataclass
class Node:
    tag: str
    attrib: dict[str, str]
    line: int
    children: list[Node] = field(default_factory=list)
    text: str = ""

    def find(self, tag: str) -> Node | None:
        return next((c for c in self.children if c.tag == tag), None)

    def all(self, tag: str) -> list[Node]:
        return [c for c in self.children if c.tag == tag]


#: size cap of one CASPR XML file, bytes (the shipped models are under 20 KiB)
MAX_XML_BYTES = 4 << 20
#: most elements one file may hold
MAX_ELEMENTS = 100_000


def _is_url(arg: str) -> bool:
    """``scheme://...`` (a URL, which is refused: only local files are read)."""
    head, sep, _ = arg.partition("://")
    return bool(sep) and head.replace("+", "").replace("-", "").replace(".", "").isalnum()


def parse_xml(path: str | Path) -> Node:
    """The element tree of a local XML file with each element's line.

    The file is read by the project's reader (a regular file of at most
    :data:`MAX_XML_BYTES`; a FIFO, a device or a directory is refused) and the bytes are
    handed to expat, so nothing but the named file is ever opened: a URL argument is
    refused, no external DTD or entity is fetched, and a document that declares an entity
    (internal or external; the "billion laughs" expansion) is refused. A document type
    declaration without entities (CASPR's ``<!DOCTYPE ... SYSTEM "bodies.dtd">``) is
    accepted and its DTD is not read.
    """
    from hal.yamlfile import YamlFileError, read_bytes

    if _is_url(str(path)):
        raise CasprError(f"{path}: a URL; import-caspr reads local files only (download it "
                         "first and name the file)")
    try:
        raw = read_bytes(path, "CASPR file", MAX_XML_BYTES)
    except YamlFileError as exc:
        raise CasprError(str(exc)) from None
    root: list[Node] = []
    stack: list[Node] = []
    texts: list[list[str]] = []
    count = [0]
    parser = xml.parsers.expat.ParserCreate()

    def refuse_entity(name: str, *_: object) -> None:
        raise CasprError(f"{path}, line {parser.CurrentLineNumber}: declares the entity "
                         f"{name!r}; entity declarations are refused (no expansion, no "
                         "external file is read)")

    def start(name: str, attrs: dict[str, str]) -> None:
        count[0] += 1
        if count[0] > MAX_ELEMENTS:
            raise CasprError(f"{path}: more than {MAX_ELEMENTS} elements; allowed at most that")
        node = Node(name, dict(attrs), int(parser.CurrentLineNumber))
        if stack:
            stack[-1].children.append(node)
        else:
            root.append(node)
        stack.append(node)
        texts.append([])

    def end(name: str) -> None:
        stack.pop().text = "".join(texts.pop())  # joined once: linear in the text

    def chars(content: str) -> None:
        if texts:
            texts[-1].append(content)

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.EntityDeclHandler = refuse_entity
    parser.UnparsedEntityDeclHandler = refuse_entity
    parser.SetParamEntityParsing(xml.parsers.expat.XML_PARAM_ENTITY_PARSING_NEVER)
    try:
        parser.Parse(raw, True)
    except xml.parsers.expat.ExpatError as exc:
        raise CasprError(f"{path}: cannot read as XML: {xml.parsers.expat.errors.messages[exc.code]}"
                         f" at line {exc.lineno}, column {exc.offset + 1}") from None
    if not root:
        raise CasprError(f"{path}: no XML element")
    return root[0]


def _err(src: str | Path, node: Node, msg: str) -> CasprError:
    return CasprError(f"{src}, line {node.line}: <{node.tag}>: {msg}")


def _nums(src: str | Path, node: Node | None, parent: Node, tag: str, size: int) -> list[float]:
    if node is None:
        raise _err(src, parent, f"missing <{tag}> ({size} numbers)")
    try:
        vals = [float(v) for v in node.text.split()]
    except ValueError:
        raise _err(src, node, f"expected {size} numbers, got {node.text.strip()!r}") from None
    if len(vals) != size or not all(math.isfinite(v) for v in vals):
        raise _err(src, node, f"expected {size} finite numbers, got {node.text.strip()!r}")
    return vals


def _attr_nums(src: str | Path, node: Node, key: str, size: int) -> list[float] | None:
    if key not in node.attrib:
        return None
    try:
        vals = [float(v) for v in node.attrib[key].split()]
    except ValueError:
        raise _err(src, node, f"attribute {key}={node.attrib[key]!r}: expected {size} "
                   "numbers") from None
    if len(vals) != size:
        raise _err(src, node, f"attribute {key} has {len(vals)} numbers; expected {size}")
    return vals


def _rot_xyz(a: float, b: float, c: float) -> np.ndarray:
    ca, sa, cb, sb, cc, sc = math.cos(a), math.sin(a), math.cos(b), math.sin(b), math.cos(c), \
        math.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def _rotvec(r: np.ndarray) -> np.ndarray:
    """The rotation vector of a rotation matrix (angle < π)."""
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(r)) - 1.0)))
    th = math.acos(c)
    v = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if th < 1e-9:
        return 0.5 * v
    if math.pi - th < 1e-6:
        raise ValueError("home orientation at 180°: no unique rotation vector")
    return th / (2.0 * math.sin(th)) * v


def import_caspr(bodies: str | Path, cables: str | Path, cable_set: str | None = None,
                 name: str | None = None) -> RobotDescription:
    """A :class:`RobotDescription` from CASPR ``bodies`` and ``cables`` files."""
    broot = parse_xml(bodies)
    if broot.tag == "links":  # the older CASPR layout (NIST_RoboCrane, simple_spatial)
        links: Node | None = broot
    elif broot.tag == "bodies_system":
        links = broot.find("links")
    else:
        raise _err(bodies, broot, "expected <bodies_system> (or the older <links>) at top level")
    if links is None:
        raise _err(bodies, broot, "missing <links>")
    for c in links.children:
        if c.tag != "link_rigid":
            raise _err(bodies, c, "only <link_rigid> links are supported")
    rigid = links.all("link_rigid")
    if len(rigid) != 1:
        where = rigid[1] if len(rigid) > 1 else links
        raise _err(bodies, where, f"{len(rigid)} links: only single-link robots (SCDM with one "
                   "link_rigid) can be imported; multi-link robots are not representable")
    link = rigid[0]
    joint = link.find("joint")
    if joint is None:
        raise _err(bodies, link, "missing <joint>")
    jtype = joint.attrib.get("type", "")
    if jtype == "PLANAR_XY":
        kind, nq = "xyth", 3
    elif jtype == "SPATIAL_EULER_XYZ":
        kind, nq = "xyz", 6
    else:
        raise _err(bodies, joint, f"joint type {jtype!r} not supported; allowed: PLANAR_XY, "
                   "SPATIAL_EULER_XYZ")
    q0 = _attr_nums(bodies, joint, "q_initial", nq) or [0.0] * nq
    qmin = _attr_nums(bodies, joint, "q_min", nq)
    qmax = _attr_nums(bodies, joint, "q_max", nq)
    phys = link.find("physical")
    if phys is None:
        raise _err(bodies, link, "missing <physical>")
    mass_node = phys.find("mass")
    if mass_node is None:
        raise _err(bodies, phys, "missing <mass>")
    try:
        mass = float(mass_node.text)
    except ValueError:
        raise _err(bodies, mass_node, f"mass {mass_node.text.strip()!r} is not a number") from None
    com = _nums(bodies, phys.find("com_location"), phys, "com_location", 3)
    inert = phys.find("inertia")
    if inert is None:
        raise _err(bodies, phys, "missing <inertia>")
    if inert.attrib.get("ref", "com") != "com":
        raise _err(bodies, inert, f"inertia ref={inert.attrib['ref']!r} not supported; allowed: com")
    ivals = {}
    for key in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"):
        nd = inert.find(key)
        if nd is None:
            raise _err(bodies, inert, f"missing <{key}>")
        ivals[key] = _nums(bodies, nd, inert, key, 1)[0]
    # the joint's location in the base frame (CASPR's r_PJ): the platform's position is
    # that offset plus the joint's translation q (Cubic_Spatial puts its joint at the
    # platform's corner clearance, so q = 0 is not the base origin)
    offset = [0.0, 0.0, 0.0]
    parent = link.find("parent")
    if parent is not None:
        loc = parent.find("location")
        if loc is not None:
            offset = _nums(bodies, loc, parent, "location", 3)
            if kind == "xyth" and abs(offset[2]) > 1e-12:
                raise _err(bodies, loc, f"parent location z = {offset[2]:g} m: a PLANAR_XY "
                           "robot's joint must lie in the plane z = 0")
    n_pos = 2 if kind == "xyth" else 3
    q0 = [v + (offset[i] if i < n_pos else 0.0) for i, v in enumerate(q0)]
    if qmin and qmax:
        qmin = [v + (offset[i] if i < n_pos else 0.0) for i, v in enumerate(qmin)]
        qmax = [v + (offset[i] if i < n_pos else 0.0) for i, v in enumerate(qmax)]
    # cables
    croot = parse_xml(cables)
    if croot.tag != "cables":
        raise _err(cables, croot, "expected <cables> at top level")
    want = cable_set or croot.attrib.get("default_cable_set")
    sets = croot.all("cable_set")
    chosen = next((s for s in sets if s.attrib.get("id") == want), None)
    if chosen is None:
        raise _err(cables, croot, f"cable set {want!r} not found; sets: "
                   f"{[s.attrib.get('id') for s in sets]}")
    d = 3 if kind == "xyz" else 2
    cab: list[CableDesc] = []
    acts: list[ActuatorDesc] = []
    params: list[KinParam] = []
    com_v = np.asarray(com)
    for c in chosen.children:
        if c.tag != "cable_ideal":
            raise _err(cables, c, f"cable model <{c.tag}> not supported; allowed: cable_ideal")
        k = len(cab) + 1
        props = c.find("properties")
        if props is None:
            raise _err(cables, c, "missing <properties>")
        fmin = _nums(cables, props.find("force_min"), props, "force_min", 1)[0]
        fmax = _nums(cables, props.find("force_max"), props, "force_max", 1)[0]
        att = c.find("attachments")
        if att is None:
            raise _err(cables, c, "missing <attachments>")
        for a in att.children:
            if a.tag != "attachment":
                raise _err(cables, a, f"<{a.tag}> not supported (pulleys and other routing "
                           "elements cannot be represented); allowed: two <attachment>")
        pts = att.all("attachment")
        if len(pts) != 2:
            raise _err(cables, att, f"{len(pts)} attachments: exactly two (base, platform) "
                       "are supported")
        ref = c.attrib.get("attachment_reference", "joint")
        if ref not in ("joint", "com"):
            raise _err(cables, c, f"attachment_reference={ref!r} not supported; allowed: "
                       "joint, com")
        base: np.ndarray | None = None
        plat: np.ndarray | None = None
        for a in pts:
            ln = a.find("link")
            link_no = _nums(cables, ln, a, "link", 1)[0]
            assert ln is not None  # _nums raised otherwise
            at_m = np.asarray(_nums(cables, a.find("location"), a, "location", 3))
            if link_no == 0:
                base = at_m
            elif link_no == 1:
                plat = at_m + (com_v if ref == "com" else 0.0)
            else:
                raise _err(cables, ln, f"link {link_no:g}: single-link robots only (0 or 1)")
        if base is None or plat is None:
            raise _err(cables, att, "needs one attachment on link 0 and one on link 1")
        if kind == "xyth" and (abs(base[2]) > 1e-12 or abs(plat[2]) > 1e-12):
            raise _err(cables, att, "a PLANAR_XY robot needs z = 0 attachments")
        names = tuple(f"a{k}{ax}" for ax in "xyz"[:d])
        params += [KinParam(nm, float(v), float(v)) for nm, v in zip(names, base[:d], strict=True)]
        cname = c.attrib.get("name", f"cable {k}")
        cab.append(CableDesc(cname, names, tuple(float(v) for v in plat[:d]), k - 1))
        acts.append(ActuatorDesc(cname, fmin, fmax, DRUM_RADIUS_M))
    if not cab:
        raise _err(cables, chosen, "no cables in the set")
    anchors = np.array([[p.nominal for p in params[i * d:(i + 1) * d]] for i in range(len(cab))])
    if kind == "xyth":
        home: tuple[float, ...] = (q0[0], q0[1], q0[2])
        inertia: tuple[float, ...] = (ivals["Izz"],)
        grav: tuple[float, ...] = (0.0, 0.0)
        com_t: tuple[float, ...] = (com[0], com[1])
        rot0: tuple[float, ...] = (0.0, 0.0, 0.0)
        rot_lim = [(-0.35, 0.35)]
        if qmin and qmax:
            rot_lim = [(max(qmin[2], -math.pi / 2), min(qmax[2], math.pi / 2))]
    else:
        home = (q0[0], q0[1], q0[2], 0.0, 0.0, 0.0)
        inertia = tuple(ivals[k] for k in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"))
        grav = (0.0, 0.0, -G_CASPR)
        com_t = tuple(com)
        try:
            rot0 = tuple(float(v) for v in _rotvec(_rot_xyz(*q0[3:6])))
        except ValueError as exc:
            raise CasprError(f"{bodies}: q_initial orientation {list(q0[3:6])}: {exc}; a "
                             "description needs a home orientation below 180°") from None
        rot_lim = [(-0.35, 0.35)] * 3  # the Euler limits do not map to the rotation vector
    # workspace box per position axis: q_min/q_max when given, else home ± a quarter of the
    # frame size; kept inside the anchors' extent, or on home's side of an anchor plane
    # (all anchors at one height, as in suspended robots)
    frame = float(np.max(np.ptp(anchors, axis=0)))
    pos_lo, pos_hi = [], []
    for i in range(d):
        lo_i = qmin[i] if qmin else home[i] - 0.25 * frame
        hi_i = qmax[i] if qmax else home[i] + 0.25 * frame
        amin, amax = float(anchors[:, i].min()), float(anchors[:, i].max())
        if amax - amin > 0.05 * frame:
            lo_i, hi_i = max(lo_i, amin), min(hi_i, amax)
        elif home[i] < amin:
            hi_i = min(hi_i, amin - 0.05 * frame)
        else:
            lo_i = max(lo_i, amax + 0.05 * frame)
        pos_lo.append(float(lo_i))
        pos_hi.append(float(hi_i))
    lo = tuple(pos_lo + [a for a, _ in rot_lim])
    hi = tuple(pos_hi + [b for _, b in rot_lim])
    return RobotDescription(
        name=name or Path(bodies).stem.replace("_bodies", ""), kind=kind, mass_kg=mass,
        com_m=com_t, inertia_kgm2=inertia, gravity_m_s2=grav, cables=tuple(cab),
        actuators=tuple(acts), params=tuple(params), home=home, workspace_lo=lo,
        workspace_hi=hi, home_rotation=rot0, source=f"{bodies} + {cables}")
