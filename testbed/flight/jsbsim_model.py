"""Any JSBSim model as the six-DOF truth's airframe (docs/aircraft.md, "Bringing a JSBSim
model"): find it, read what the deck must agree with, and build its callback-driven
variant.

* :func:`find_model`: ``NAME`` is ``aircraft/NAME/NAME.xml`` in a user's JSBSim root
  (``jsbsim_root``), else among the built-in aircraft, else in the installed jsbsim
  package's own root (about 60 models: ``737``, ``c172p``, ``global5000``, …).
* :func:`read_model`: the model's ``<metrics>`` (wing area, span, chord, AERORP), its CG and
  its engines, in SI units and the structural frame (x aft, y right, z up, metres).
* :func:`callback_variant`: the model with its ``<aerodynamics>`` replaced by the six body-axis
  loads the testbed sets every step (``ext/aero/*``, lbf and ft·lbf about AERORP, as
  ``aircraft/transport/transport.xml`` reads them) and its network ``<input>``/``<output>``
  elements dropped; mass, inertia, CG, point masses, propulsion, flight controls and ground
  reactions kept as they are. It is written to a cache folder (never beside the user's
  files), keyed by the source file's content, as a JSBSim root of its own whose ``engine``
  and ``systems`` folders are the source root's.
* :func:`check_metrics`: a deck whose span or area disagrees with the model's by more than
  10 % is an error naming both, unless confirmed.
"""

from __future__ import annotations

import hashlib
import math
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbed.common.errors import InputError
from testbed.common.resources import aircraft_dir
from testbed.common.units import FT, IN

LENGTH = {"M": 1.0, "FT": FT, "IN": IN}
AREA = {"M2": 1.0, "FT2": FT * FT}
METRICS_TOLERANCE = 0.10  # relative span or area mismatch accepted without confirmation
VARIANT_VERSION = 2  # bump when the variant's construction changes (cache key)
# the loads the testbed sets (body axes, lbf and ft·lbf about AERORP)
LOAD_AXES = (("X", "ext/aero/fx-lbs"), ("Y", "ext/aero/fy-lbs"), ("Z", "ext/aero/fz-lbs"),
             ("ROLL", "ext/aero/l-ftlbs"), ("PITCH", "ext/aero/m-ftlbs"),
             ("YAW", "ext/aero/n-ftlbs"))  # fmt: skip


@dataclass(frozen=True)
class ModelSource:
    """Where a JSBSim model was found: its file, the JSBSim root it belongs to (its
    ``engine`` and ``systems`` folders) and which of the three places it is."""

    name: str
    xml: Path
    root: Path
    origin: str  # "jsbsim_root", "built-in" or "jsbsim package"


@dataclass(frozen=True)
class ModelInfo:
    """What the testbed reads from a model file (SI, structural frame x aft, y right, z up):
    ``<metrics>`` wing area (m²), span and chord (m), AERORP (m); the empty-weight CG (m);
    the engines' file names, their thrusters' types and locations (E, 3) (m); the ground
    contacts' locations (C, 3) (m)."""

    wing_area: float
    span: float
    chord: float
    aerorp: np.ndarray
    cg: np.ndarray | None
    engines: tuple[str, ...]
    thrusters: tuple[str, ...]
    thruster_locations: np.ndarray
    contacts: np.ndarray


def jsbsim_package_root() -> Path:
    """The installed jsbsim package's own root (aircraft/, engine/, systems/)."""
    import jsbsim  # noqa: PLC0415 (JSBSim only where a model is wanted)

    return Path(jsbsim.get_default_root_dir())


def find_model(name: str, jsbsim_root: Path | None = None) -> ModelSource:
    """``aircraft/NAME/NAME.xml`` under ``jsbsim_root``, else the built-in aircraft, else the
    jsbsim package's root; InputError naming every place looked in."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        raise InputError(f"aircraft = {name!r}: expected a JSBSim model's name (its folder "
                         "aircraft/NAME/ holds NAME.xml)")  # fmt: skip
    pkg = jsbsim_package_root()  # also the built-ins' engines and systems
    places: list[tuple[str, Path, Path]] = []
    if jsbsim_root is not None:
        places.append(("jsbsim_root", Path(jsbsim_root) / "aircraft" / name, Path(jsbsim_root)))
    places.append(("built-in", aircraft_dir() / name, pkg))
    places.append(("jsbsim package", pkg / "aircraft" / name, pkg))
    for origin, folder, root in places:
        xml = folder / f"{name}.xml"
        if xml.is_file():
            return ModelSource(name, xml, root, origin)
    looked = "; ".join(str(folder / f"{name}.xml") for _, folder, _ in places)
    raise InputError(f"aircraft = {name!r}: no JSBSim model found (looked in {looked})")


# the model folder's subfolders JSBSim 1.3 reads engine and thruster files from, in its
# order, before the engine folder (FGPropulsion::FindFullPathName while reading an engine)
MODEL_ENGINE_FOLDERS = ("Engines", "engines", "Engine", "engine")


def find_engine_file(name: str, model_dir: Path, engine_dir: Path) -> Path | None:
    """Where JSBSim finds the engine or thruster file ``name`` (no ``.xml``) of a model in
    ``model_dir``: the first of :data:`MODEL_ENGINE_FOLDERS` there that has it, else the
    engine folder ``engine_dir`` (the DHC6's ``PT6A-27`` and ``Propeller`` are in
    ``aircraft/DHC6/Engines``); None if neither has it."""
    for folder in (*(model_dir / d for d in MODEL_ENGINE_FOLDERS), engine_dir):
        f = folder / f"{name}.xml"
        if f.is_file():
            return f
    return None


def parse_model(xml: Path) -> ET.ElementTree:
    """The model file's XML tree; InputError naming the file and the line (where the parser
    says) if it cannot be read or parsed."""
    try:
        return ET.parse(xml)
    except ET.ParseError as exc:
        raise InputError(f"not a readable JSBSim model ({exc})", xml, exc.position[0]) from None
    except OSError as exc:
        raise InputError(f"not a readable JSBSim model ({exc.strerror or exc})", xml) from None


def _number(text: str | None, what: str, path: Path) -> float:
    """An element's text as a finite number (InputError naming the element otherwise)."""
    try:
        value = float(text) if text is not None else math.nan
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        shown = f"{what} = {text.strip()!r}" if text and text.strip() else f"{what} is empty"
        raise InputError(f"{path}: {shown}: expected a finite number")
    return value


def _length(el: ET.Element | None, what: str, path: Path) -> float | None:
    if el is None:
        return None
    unit = el.get("unit", "FT").upper()
    if unit not in LENGTH:
        raise InputError(f"{path}: {what} unit {unit!r}: expected one of {', '.join(LENGTH)}")
    return _number(el.text, f"<{what}>", path) * LENGTH[unit]


def _location(el: ET.Element | None, path: Path) -> np.ndarray | None:
    """A ``<location unit=…>`` element → (x, y, z) m; JSBSim's default unit is the inch."""
    if el is None:
        return None
    unit = el.get("unit", "IN").upper()
    if unit not in LENGTH:
        raise InputError(f"{path}: location unit {unit!r}: expected one of {', '.join(LENGTH)}")
    name = el.get("name", "")
    xyz = [_number(el.findtext(k, "0"), f"<location name={name!r}> <{k}>", path) for k in "xyz"]
    return np.array(xyz) * LENGTH[unit]


def read_model(xml: Path) -> ModelInfo:
    """The model's metrics, CG and engines (:class:`ModelInfo`); InputError if the file is
    not a JSBSim model or lacks its wing area, span or AERORP, or one of their numbers is
    not a finite number."""
    root = parse_model(xml).getroot()
    if root.tag != "fdm_config":
        raise InputError(f"{xml}: not a JSBSim model (root element <{root.tag}>, expected "
                         "<fdm_config>)")  # fmt: skip
    m = root.find("metrics")
    if m is None:
        raise InputError(f"{xml}: no <metrics> (wing area, span, AERORP)")
    area_el = m.find("wingarea")
    span = _length(m.find("wingspan"), "wingspan", xml)
    chord = _length(m.find("chord"), "chord", xml)
    aerorp = _location(m.find("location[@name='AERORP']"), xml)
    if area_el is None or span is None or aerorp is None:
        raise InputError(f"{xml}: <metrics> needs <wingarea>, <wingspan> and the AERORP "
                         "location")  # fmt: skip
    unit = area_el.get("unit", "FT2").upper()
    if unit not in AREA:
        raise InputError(f"{xml}: wingarea unit {unit!r}: expected one of {', '.join(AREA)}")
    engines = tuple(e.get("file", "") for e in root.iterfind("propulsion/engine"))
    thrusters = tuple(t.get("file", "") for t in root.iterfind("propulsion/engine/thruster"))

    def points(where: str) -> np.ndarray:
        rows = [_location(loc, xml) for loc in root.iterfind(where)]
        return np.array(rows).reshape(-1, 3)

    return ModelInfo(
        wing_area=_number(area_el.text, "<wingarea>", xml) * AREA[unit],
        span=span,
        chord=chord if chord is not None else math.nan,
        aerorp=aerorp,
        cg=_location(root.find("mass_balance/location[@name='CG']"), xml),
        engines=engines,
        thrusters=thrusters,
        thruster_locations=points("propulsion/engine/thruster/location"),
        contacts=points("ground_reactions/contact/location"),
    )


def check_metrics(
    deck_span: float, deck_area: float, info: ModelInfo, model: str, confirmed: bool
) -> list[str]:
    """The deck's reference span and area (m, m²) against the model's ``<metrics>``: each
    mismatch beyond 10 % as a sentence naming both values; InputError with them unless
    ``confirmed`` (the scenario's key says the pair is meant)."""
    out = []
    for what, deck, mdl, unit in (("span", deck_span, info.span, "m"),
                                  ("area", deck_area, info.wing_area, "m²")):  # fmt: skip
        if abs(deck - mdl) > METRICS_TOLERANCE * abs(mdl):
            out.append(f"the deck's reference {what} {deck:.4g} {unit} differs from the "
                       f"JSBSim model {model!r}'s <metrics> {mdl:.4g} {unit} by "
                       f"{100 * (deck / mdl - 1):+.0f} %")  # fmt: skip
    if out and not confirmed:
        raise InputError("; ".join(out) + " (more than 10 %: the deck and the model are not "
                         "the same aircraft; set [aircraft] metrics_mismatch = \"accept\" if "
                         "they are meant to fly together)")  # fmt: skip
    return out


def _variant_tree(src: ModelSource) -> ET.ElementTree:
    """The source model with the callback-driven aerodynamics (module docstring)."""
    tree = parse_model(src.xml)
    root = tree.getroot()
    for tag in ("input", "output"):  # network and file outputs: none in a test run
        for el in root.findall(tag):
            root.remove(el)
    aero = root.find("aerodynamics")
    at = list(root).index(aero) if aero is not None else len(root)
    if aero is not None:
        root.remove(aero)
    new = ET.Element("aerodynamics")
    for _, prop in LOAD_AXES:
        p = ET.SubElement(new, "property", value="0")
        p.text = prop
    for axis, prop in LOAD_AXES:
        a = ET.SubElement(new, "axis", name=axis)
        f = ET.SubElement(a, "function", name=f"aero/ext/{axis.lower()}")
        ET.SubElement(f, "property").text = prop
    new.tail = "\n"
    root.insert(at, new)
    _lost_part_placeholder(root)
    return tree


def _lost_part_placeholder(root: ET.Element) -> None:
    """Point mass 0 of the variant: a zero-weight placeholder at the CG that a damage's
    mass loss sets to the lost part's negative weight (``[sixdof] mass_loss``,
    :meth:`~testbed.flight.jsbsim_host.JSBSimHost.set_lost_mass`), inserted before the
    model's own point masses."""
    mb = root.find("mass_balance")
    if mb is None:
        return
    cg = mb.find("location[@name='CG']")
    pm = ET.Element("pointmass", name="testbed lost part")
    w = ET.SubElement(pm, "weight", unit="LBS")
    w.text = "0.0"
    loc = ET.SubElement(pm, "location", unit=cg.get("unit", "IN") if cg is not None else "IN")
    for k in "xyz":
        ET.SubElement(loc, k).text = cg.findtext(k, "0") if cg is not None else "0"
    pm.tail = "\n"
    children = list(mb)
    first = next((i for i, el in enumerate(children) if el.tag == "pointmass"), len(children))
    mb.insert(first, pm)


def default_cache() -> Path:
    """The variants' cache folder: ``$TESTBED_CACHE`` or ``$XDG_CACHE_HOME/testbed`` (else
    ``~/.cache/testbed``), falling back on the temporary folder where that is not
    writable."""
    base = os.environ.get("TESTBED_CACHE")
    if base:
        return Path(base) / "jsbsim"
    xdg = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    path = Path(xdg) / "testbed" / "jsbsim"
    try:
        path.mkdir(parents=True, exist_ok=True)
        return path
    except OSError:
        return Path(tempfile.gettempdir()) / "testbed-jsbsim"


def callback_variant(src: ModelSource, cache: Path | None = None) -> Path:
    """Build (or find, built before) the callback-driven variant of a model; returns its
    JSBSim root: ``ROOT/aircraft/NAME/NAME.xml``, ``ROOT/engine`` and ``ROOT/systems`` the
    source root's. The model folder's other files (systems, init files) are linked beside
    the variant so that the model's relative references resolve. Written atomically (a
    temporary folder renamed), so concurrent workers may build the same variant."""
    text = src.xml.read_bytes()
    key = hashlib.sha256(text + f"v{VARIANT_VERSION}:{src.xml.resolve()}".encode()).hexdigest()
    base = Path(cache) if cache is not None else default_cache()
    root = base / f"{src.name}-{key[:16]}"
    target = root / "aircraft" / src.name / f"{src.name}.xml"
    if target.is_file():
        return root
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{src.name}-", dir=base))
    folder = tmp / "aircraft" / src.name
    folder.mkdir(parents=True)
    for item in src.xml.parent.iterdir():
        if item.name != src.xml.name:
            (folder / item.name).symlink_to(item.resolve())
    for sub in ("engine", "systems"):
        if (src.root / sub).is_dir():
            (tmp / sub).symlink_to((src.root / sub).resolve())
    _variant_tree(src).write(folder / f"{src.name}.xml", encoding="utf-8", xml_declaration=True)
    try:
        tmp.rename(root)
    except OSError:  # another worker was first: use its (identical) variant
        if not target.is_file():
            raise
    return root
