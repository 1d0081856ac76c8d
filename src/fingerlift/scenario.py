"""Scenario files: read, validate and place the object on the table.

A scenario is a TOML file; every section and key, with its type, unit, default and range, and
the frames the points are given in, is documented in ``docs/scenario.md`` (generated from and
tested against the models below). :func:`load_scenario` validates every value and raises
:class:`~fingerlift.errors.ScenarioError` naming the file and the key. Units are SI: metres,
pascals, kilograms per cubic metre.

Numbers are strict: a string or a boolean is never read as a number, an integer key does not
take a float, and every number must be finite. Beyond each key's own range, the material must be
neither absurdly soft nor absurdly stiff for the object's size, on the dimensionless stiffness
(:data:`STIFFNESS_RANGE`).
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from . import geometry
from .constants import GRAVITY  # noqa: F401  (re-exported: fingerlift.scenario.GRAVITY)
from .errors import LimitError, ScenarioError


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


#: a coordinate (m): a finite number, never a string or a boolean
Coord = Annotated[float, Field(strict=True)]
Point = tuple[Coord, Coord]

#: largest length of any kind (m) accepted anywhere in a scenario
MAX_LENGTH = 1e3

#: sane range of the dimensionless stiffness, by object kind: a ring's bending stiffness over its
#: weight, E h^3 / (rho g L^4), and a solid's modulus over the gravity stress, E / (rho g L),
#: with L the object's largest extent. Below the range gravity alone folds the object (strains
#: far outside linear elasticity); above it the object is rigid to round-off.
STIFFNESS_RANGE = {"hollow": (1e-6, 1e10), "solid": (10.0, 1e8)}
STIFFNESS_NAME = {"hollow": "E h^3 / (rho g L^4)", "solid": "E / (rho g L)"}
#: Largest displacement of a ring's linear resting state, as a fraction of its size L, beyond which
#: the command line warns (:meth:`Scenario.rest_warning`): the paper's ellipse sags by 0.071 L; a
#: softer ring of the same shape at E = 1e4 Pa sagged by 357 L (58 m below the table) and still got
#: a "proven" verdict without a word.
SAG_LIMIT = 0.5


class ObjectSpec(_Strict):
    """``[object]``: the shape, its discretization and its depth (all lengths in m)."""

    kind: Literal["hollow", "solid"] = Field(
        description="hollow: a ring of line segments (the outline is the wall's centre line); solid: a plane-stress triangle mesh")
    shape: Literal["ellipse", "polygon"] = Field(description="ellipse (give width and height) or polygon (give vertices)")
    width: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH, description="ellipse: full extent along x (m)")
    height: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH, description="ellipse: full extent along y (m)")
    vertices: list[Point] | None = Field(default=None, description="polygon: the outline [[x, y], ...], either orientation, as given (m)")
    nodes: int = Field(strict=True, ge=8, description="nodes on the ring (hollow) or on the boundary (solid), equally spaced; at least the polygon's vertices")
    wall: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH, description="hollow: in-plane wall thickness h, thinner than a fifth of the smaller extent (m)")
    depth: float = Field(strict=True, gt=0, le=MAX_LENGTH, description="extent along z: the ring's width w, the solid's thickness (m)")
    max_area: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH**2, description="solid: largest triangle area; default: an equilateral triangle on the boundary spacing (m^2)")
    grading: bool = Field(
        strict=True, default=False,
        description=(
            "solid: grade the mesh toward the contacts. The boundary spacing is fine around each finger's "
            "contact point and the table contact (the lowest point) and grows to the coarse spacing "
            "perimeter / nodes elsewhere; the interior triangles follow (Triangle's 20 degree quality bound), "
            "up to max_area (default: an equilateral triangle of the coarse spacing). The fine spacing comes "
            "from the expected plane Hertz half-width a = sqrt(4 P R* / (pi E depth)) of each contact, with "
            "P = contact_load, 1/R* = 1/finger_radius + the outline's curvature there (the table: 1/R* = the "
            "curvature). Off (the default): nodes equally spaced in arc length, as before. "
            "With grading on, 'nodes' is the number of boundary nodes of the coarse spacing, the fingers snap "
            "to that coarse outline, and the boundary gets more nodes"))
    patch_nodes: float = Field(
        default=8.0, ge=1, le=1000,
        description="solid, with grading: boundary nodes across the expected patch width 2 a (fine spacing 2 a / patch_nodes)")
    grading_extent: float = Field(
        default=3.0, ge=0, le=1000,
        description="solid, with grading: the fine spacing holds within this many expected half-widths a "
                    "(arc length) of each contact point; the patch grows as the fingers squeeze")
    grading_growth: float = Field(
        default=0.25, gt=0, le=1000,
        description="solid, with grading: beyond the fine zone the spacing grows by this many metres per metre "
                    "of arc length (about this ratio between neighbouring edges)")
    contact_load: float | None = Field(
        default=None, gt=0,
        description="solid, with grading: the normal load (N) of the Hertz estimate of every contact; "
                    "default the object's weight")


class MaterialSpec(_Strict):
    """``[material]``: linear elastic, isotropic."""

    young: float = Field(strict=True, gt=0, le=1e15, description="Young's modulus E (Pa)")
    poisson: float = Field(strict=True, default=0.3, gt=-1.0, lt=0.5, description="Poisson's ratio")
    density: float = Field(strict=True, gt=0, le=1e6, description="density rho (kg/m^3)")


class GraspSpec(_Strict):
    """``[grasp]``: friction, safety factor and finger placement."""

    mu: float = Field(strict=True, ge=0, le=100, description="finger friction coefficient")
    kappa: float = Field(strict=True, gt=0, le=1, description="safety factor on the friction cone")
    fingers: tuple[Point, Point] = Field(
        description="two points [[x, y], [x, y]] on or near the outline (within 5 % of the smaller extent), in the placed frame (m)")
    supports: tuple[Point, Point] | None = Field(
        default=None, description="hollow: the two table supports, in the placed frame; default: the two nodes straddling the lowest point (m)")
    finger_radius: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH, description="solid: fingertip radius (m)")


class PlannerSpec(_Strict):
    """``[planner]``: the randomized planner. Lengths are relative to the goal's norm."""

    backend: Literal["rrt", "ompl"] = Field(default="rrt", description="rrt: the paper's modified RRT; ompl: OMPL's planners (extra fingerlift[ompl])")
    algorithm: Literal["RRT", "RRTConnect", "RRTstar", "BITstar"] = Field(default="RRT", description="OMPL planner (backend = 'ompl' only)")
    max_iterations: int = Field(strict=True, default=20000, ge=1, description="RRT iterations (samples drawn)")
    goal_bias: float = Field(strict=True, default=0.1, ge=0, le=1, description="probability of sampling the goal")
    step: float = Field(strict=True, default=0.3, gt=0, description="largest edge, as a fraction of |goal|")
    sample_scale: float = Field(strict=True, default=1.5, gt=0, description="half-width of the sampling box, in |goal|")
    sigma: float = Field(strict=True, default=0.5, gt=0, description="std. dev. of the vulnerability sampling, eq. (24)")
    mean: float = Field(strict=True, default=0.0, ge=0, le=1, description="mean of the vulnerability sampling, eq. (24)")
    max_rejections: int = Field(strict=True, default=200, ge=1, description="rejection-sampling tries per sample")
    coordinates: Literal["displacement", "force"] = Field(
        default="displacement",
        description="hollow, backend 'rrt': where the RRT samples, measures distances and steers: 'displacement', "
                    "the finger displacements (the paper's); 'force', the finger forces they cause (eq. 16), where "
                    "the valid cone at rest is wide. The sampling box is the displacement one cut to the force box "
                    "of the same sample_scale; step is relative to the goal's force; edges are certified exactly "
                    "either way")
    postprocess: Literal["min-turn", "sequential"] = Field(default="min-turn", description="turn removal: fewest turns, or the paper's sequential pass")
    solid_iterations: int = Field(
        strict=True, default=400, ge=1,
        description="solid: RRT iterations per planning round, at most max_iterations (each edge is a contact simulation)")
    max_rounds: int = Field(
        strict=True, default=4, ge=1,
        description="solid: goal-estimate / planning rounds (Section IV-C) until the contact regions agree")
    squeeze_limit: float = Field(
        strict=True, default=0.1, gt=0, le=1,
        description="solid: the first squeeze for a contact region goes up to this fraction of the fingertip distance")
    squeeze_samples: int = Field(
        strict=True, default=40, ge=1,
        description="solid: equal squeeze motions up to squeeze_limit, the goal estimated after each")
    exact_iterations: int = Field(
        strict=True, default=200, ge=0,
        description="hollow, [mechanics] model = 'nonlinear': iterations of the tree search under exact mechanics, "
                    "at most max_iterations (each edge is an exact continuation); 0: no tree search")
    solid_sampler: Literal["uniform", "vulnerability"] = Field(
        default="uniform",
        description="solid: 'uniform' samples the box of sample_scale; 'vulnerability' (eq. 24) accepts a "
                    "sample with the truncated normal density (mean, sigma) of the vulnerability D of the "
                    "contact state simulated at the nearest tree state, tried up to max_rejections times")


class ReplaySpec(_Strict):
    """``[replay]``: the quasi-static execution of the path."""

    states_per_segment: int = Field(strict=True, default=20, ge=2, description="replayed states per path segment, both ends included (at most [limits] replay_states)")
    hang: float = Field(strict=True, default=0.01, ge=0, le=MAX_LENGTH, description="lift past lift-off, along +y (m)")
    hang_states: int = Field(strict=True, default=5, ge=0, description="replayed states while hanging")


class MechanicsSpec(_Strict):
    """``[mechanics]``: the model of the object's deformation."""

    model: Literal["linear", "nonlinear"] = Field(
        default="linear",
        description="linear: the paper's, about the undeformed shape; nonlinear: geometrically exact")
    table: Literal["supports", "nodes"] = Field(
        default="supports",
        description="hollow: 'supports', the paper's table (two support nodes held, docs/table-contact.md); "
                    "'nodes', every node a unilateral frictionless table contact (linear and exact mechanics)")


#: A solid's fingertip radius must be at least this fraction of the object's size: the contact
#: simulation moves a fingertip by at most ``MAX_STEP_RADIUS`` R a step (so that it passes over no
#: boundary segment between two checks), and a 1e-6 m fingertip on a 0.1 m object took more than
#: 15 minutes to plan.
MIN_FINGER_RATIO = 1e-3
#: :data:`fingerlift.solid.contact.MAX_STEP_RADIUS` (a value handed down, not imported upward).
MAX_STEP_RADIUS = 0.5


class LimitsSpec(_Strict):
    """``[limits]``: the largest problem a run accepts, checked when the scenario is read.

    Each limit refuses, with a message naming it, a scenario that would take minutes and
    gigabytes; raise it here to run such a scenario anyway.
    """

    nodes: int = Field(strict=True, default=100_000, ge=8, description="most outline nodes ([object] nodes)")
    triangles: int = Field(strict=True, default=200_000, ge=1,
                           description="most triangles of a solid's mesh, as estimated from the outline's area and max_area")
    replay_states: int = Field(strict=True, default=1000, ge=2, description="most [replay] states_per_segment")
    memory_mb: int = Field(strict=True, default=1000, ge=1,
                           description="most memory (MB) of a solid's condensation onto its boundary nodes: about "
                                       "16 bytes x triangles x boundary nodes, as estimated")


class ScenarioModel(_Strict):
    """A whole scenario file: top-level keys and sections."""

    name: str = Field(default="scenario", description="free text")
    seed: int = Field(strict=True, default=0, ge=0, description="every random choice derives from it")
    object: ObjectSpec
    material: MaterialSpec
    grasp: GraspSpec
    planner: PlannerSpec = PlannerSpec()
    replay: ReplaySpec = ReplaySpec()
    mechanics: MechanicsSpec = MechanicsSpec()
    limits: LimitsSpec = LimitsSpec()


SECTIONS = {"object": ObjectSpec, "material": MaterialSpec, "grasp": GraspSpec, "planner": PlannerSpec,
            "replay": ReplaySpec, "mechanics": MechanicsSpec, "limits": LimitsSpec}


def _dotted(loc) -> str:
    """``("grasp", "fingers", 0, 1)`` -> ``"grasp.fingers[0][1]"``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _first_error(exc: ValidationError, source: str | None) -> ScenarioError:
    """One clear message for pydantic's errors: an unknown key first (it explains a missing one)."""
    errors = exc.errors()
    err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc, key = err["loc"], _dotted(err["loc"]) or None
    if err["type"] == "extra_forbidden":
        model = SECTIONS.get(loc[0], ScenarioModel) if len(loc) == 2 else ScenarioModel
        hint = difflib.get_close_matches(str(loc[-1]), list(model.model_fields), n=1, cutoff=0.6)
        message = f"unknown key {key}" + (f"; did you mean {hint[0]}?" if hint else "")
        error = ScenarioError(message, source=source)
        error.key = key
        return error
    value = err.get("input")
    if err["type"] == "finite_number":
        message = f"is not finite (got {value!r})"
    elif err["type"] in ("float_type", "int_type", "int_from_float", "bool_type", "string_type") and not isinstance(value, dict):
        message = f"{err['msg']} (got {type(value).__name__} {value!r})"
    else:
        message = err["msg"]
    return ScenarioError(message, key=key, source=source)


@dataclass(frozen=True)
class Friction:
    """The friction at the fingertips, as one value: the Coulomb coefficient and the safety factor
    that narrows its cone for planning (eqs. 29, 30). Built once, by :attr:`Scenario.grasp`, and
    handed down whole to the contact models and C-spaces of every kind.

    Attributes
    ----------
    mu : float
        Coulomb friction coefficient between fingers and object (dimensionless, >= 0): a contact
        force F with normal part F_n and tangential part F_t sticks while |F_t| <= mu F_n, so
        its cone has half-angle atan(mu).
    kappa : float
        Safety factor on the cone (dimensionless, 0 < kappa <= 1): a plan keeps every finger force
        within atan(kappa mu) of the normal; 1 (the default) is the full Coulomb cone.
    """

    mu: float
    kappa: float = 1.0

    @property
    def narrowed(self) -> float:
        """kappa mu, the tangent of the narrowed cone's half-angle."""
        return self.kappa * self.mu


@dataclass(frozen=True)
class Grasp:
    """The grasp's values that the mechanics and the planners below a scenario are handed
    (:attr:`Scenario.grasp`): the one door by which mu and kappa enter, together as
    :attr:`friction`.

    Attributes
    ----------
    friction : Friction
        mu and kappa.
    finger_radius : float or None
        Solid objects: the fingertip radius R (m); None for hollow ones.
    """

    friction: Friction
    finger_radius: float | None = None

    @property
    def mu(self) -> float:
        """Friction coefficient between fingers and object (``friction.mu``)."""
        return self.friction.mu

    @property
    def kappa(self) -> float:
        """Safety factor on the friction cone (``friction.kappa``)."""
        return self.friction.kappa


@dataclass(frozen=True)
class Placement:
    """Where a placement touches its object (:attr:`Scenario.placement`): node indices into the outline.

    Attributes
    ----------
    fingers : (int, int)
        The two finger contacts, in scenario order.
    supports : (int, int) or None
        Hollow objects: the two table supports; None for solids (they find their table contacts).
    """

    fingers: tuple[int, int]
    supports: tuple[int, int] | None = None


class Scenario:
    """A validated scenario: the object placed on the table and the grasp.

    Build it with :func:`load_scenario` or :meth:`Scenario.from_dict`.

    Attributes
    ----------
    spec : ScenarioModel
        The validated values, as read.
    outline : (n, 2) ndarray
        The counter-clockwise outline in the table frame (m): the ring's nodes for a
        hollow object, the boundary nodes for a solid.
    finger_nodes : tuple of int
        Indices into ``outline`` of the two finger contacts, in scenario order.
    support_nodes : tuple of int or None
        Hollow only: indices into ``outline`` of the two table supports.
    finger_outline : (k, 2) ndarray
        The outline whose nodes the fingers snap to (m, table frame): ``outline`` itself, except
        for a graded solid (``[object] grading``), where it is the coarse outline of ``nodes``
        equally spaced nodes (``outline`` is then graded toward the fingers, so it depends on
        where they are). Sweeps place their fingers on its nodes.
    finger_outline_nodes : tuple of int
        Indices into ``finger_outline`` of the two finger contacts (``finger_nodes`` unless graded).
    """

    def __init__(self, spec: ScenarioModel, source: str | None = None):
        self.spec = spec
        self.source = source
        self._validate_geometry()

    # -- construction -------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, source: str | None = None) -> "Scenario":
        """Validate a scenario given as a dictionary (the parsed TOML)."""
        if is_3d(data):
            return Scenario3D.from_dict(data, source=source)
        try:
            spec = ScenarioModel.model_validate(data)
        except ValidationError as exc:
            raise _first_error(exc, source) from None
        return cls(spec, source=source)

    def replace(self, **sections) -> "Scenario":
        """A copy with some values changed, e.g. ``replace(grasp={"mu": 0.5})``."""
        data = self.spec.model_dump()
        for name, value in sections.items():
            if isinstance(value, dict):
                data[name] = {**(data.get(name) or {}), **value}
            else:
                data[name] = value
        return Scenario.from_dict(data, source=self.source)

    def to_dict(self) -> dict:
        return self.spec.model_dump(mode="json")

    # -- shortcuts ----------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def seed(self) -> int:
        return self.spec.seed

    @property
    def kind(self) -> str:
        return self.spec.object.kind

    @property
    def grasp(self) -> Grasp:
        """The ``[grasp]`` values handed down (mu, kappa, fingertip radius)."""
        g = self.spec.grasp
        return Grasp(Friction(float(g.mu), float(g.kappa)), getattr(g, "finger_radius", None))

    @property
    def placement(self) -> Placement:
        """The finger and support nodes handed down."""
        supports = getattr(self, "support_nodes", None)
        return Placement(tuple(self.finger_nodes), None if supports is None else tuple(supports))

    def _error(self, message: str, key: str) -> ScenarioError:
        return ScenarioError(message, key=key, source=self.source)

    # -- geometry -----------------------------------------------------------------
    def _raw_outline(self) -> np.ndarray:
        o = self.spec.object
        if o.shape == "ellipse":
            for key in ("width", "height"):
                if getattr(o, key) is None:
                    raise self._error("required for shape = 'ellipse'", f"object.{key}")
            if o.vertices is not None:
                raise self._error("only for shape = 'polygon'", "object.vertices")
            self._check_limits()
            return geometry.ellipse_outline(o.width, o.height, o.nodes)
        if o.vertices is None:
            raise self._error("required for shape = 'polygon'", "object.vertices")
        for key in ("width", "height"):
            if getattr(o, key) is not None:
                raise self._error("only for shape = 'ellipse' (a polygon's size is its vertices')", f"object.{key}")
        v = np.asarray(o.vertices, dtype=float)
        if len(v) >= 2 and np.allclose(v[0], v[-1]):
            v = v[:-1]  # closed explicitly
        if len(v) < 3:
            raise self._error("a polygon needs at least 3 distinct vertices", "object.vertices")
        size = float(np.ptp(v, axis=0).max())
        edges = np.hypot(*(np.roll(v, -1, axis=0) - v).T)
        if size <= 0 or edges.min() <= 1e-9 * size:
            raise self._error("repeated vertex (zero-length edge)", "object.vertices")
        if not geometry.polygon_is_simple(v):  # first: a bow-tie's signed area is zero as well
            raise self._error("polygon is not simple (it crosses itself)", "object.vertices")
        if abs(geometry.signed_area(v)) <= 1e-9 * size**2:
            raise self._error("degenerate polygon (zero area)", "object.vertices")
        if o.nodes < len(v):
            raise self._error(f"must be at least the number of vertices ({len(v)})", "object.nodes")
        self._check_limits()
        return geometry.resample_polygon(v, o.nodes)

    def _limit(self, message: str, key: str, limit: str) -> LimitError:
        value = getattr(self.spec.limits, limit)
        return LimitError(f"{message}, above the limit of {value:,} ([limits] {limit}; raise it to allow this)",
                          key=key, source=self.source)

    def estimated_triangles(self) -> int:
        """About how many triangles a solid's quality mesh has, from the outline alone.

        Triangle's meshes have, as measured, about 1.6 times the outline's area over the
        triangle area bound: ``max_area``, or by default that of an equilateral triangle on the
        boundary spacing (:func:`fingerlift.fem.solid.default_max_area`); a ``max_area`` coarser
        than that grades the mesh towards the boundary instead (about 4 triangles per
        boundary node more).
        """
        o = self.spec.object
        if o.shape == "ellipse":
            a, b = o.width / 2, o.height / 2
            area = math.pi * a * b
            r = ((a - b) / (a + b)) ** 2
            perimeter = math.pi * (a + b) * (1 + 3 * r / (10 + math.sqrt(4 - 3 * r)))  # Ramanujan
        else:
            v = np.asarray(o.vertices, float)
            area = abs(geometry.signed_area(v))
            perimeter = float(np.hypot(*(np.roll(v, -1, axis=0) - v).T).sum())
        fine = math.sqrt(3.0) / 4.0 * (perimeter / o.nodes) ** 2
        if o.max_area is None or o.max_area <= fine:
            return int(1.6 * area / (fine if o.max_area is None else o.max_area))
        return int(1.6 * area / o.max_area + 4 * o.nodes)

    def graded_estimate(self) -> tuple[int, int]:
        """About how many boundary nodes and triangles the graded mesh has (with grading on).

        Around each graded point k (fingers and table contact) the spacing is
        h_k(r) = min(h0_k + growth max(0, r - extent a_k), coarse) at distance r
        (:class:`fingerlift.fem.solid.Grading`); the boundary then has about
        2 integral_0^(P/2) (1 / h_k(r) - 1 / coarse) dr nodes more than the coarse spacing gives (P
        the perimeter), and the part of the object within r of it (about a half-disk, pi r^2 / 2, at
        most the object's area) about 1.6 dA / min(sqrt(3)/4 h_k(r)^2, max_area) triangles (as
        :meth:`estimated_triangles` counts an ungraded mesh) instead of the coarse mesh's. Overlaps
        are counted twice: an upper estimate (1.2 to 1.8 times the mesh of the graded example's
        variations, tests/test_scenario.py).
        """
        gr, o = self.grading, self.spec.object
        area = abs(geometry.signed_area(self.outline))
        perimeter = float(np.hypot(*(np.roll(self.outline, -1, axis=0) - self.outline).T).sum())
        c = math.sqrt(3.0) / 4.0
        cap = c * gr.coarse**2 if o.max_area is None else o.max_area
        nodes, tris = float(o.nodes), 1.6 * area / cap + 4 * o.nodes
        for h0, a in zip(gr.fine_spacing(), gr.half_widths):
            w = gr.extent * a
            r = np.concatenate([[0.0], np.geomspace(max(1e-3 * h0, 1e-12), perimeter / 2, 4000)])
            h = np.minimum(h0 + gr.growth * np.maximum(r - w, 0.0), gr.coarse)
            dr = np.diff(r)
            hm = 0.5 * (h[1:] + h[:-1])
            nodes += 2 * float(np.sum(dr * (1.0 / hm - 1.0 / gr.coarse)))  # beyond the coarse count
            dA = np.diff(np.minimum(0.5 * math.pi * r**2, area))
            tris += 1.6 * float(np.sum(dA * (1.0 / np.minimum(c * hm**2, cap) - 1.0 / cap)))
        return int(min(nodes, 1e18)), int(min(tris, 1e18))

    def _check_graded_limits(self) -> None:
        """The size limits against the graded mesh's estimate (:meth:`graded_estimate`)."""
        lim = self.spec.limits
        nodes, tris = self.graded_estimate()
        if nodes > lim.nodes:
            raise self._limit(f"the graded boundary would have about {nodes:,} nodes", "object.patch_nodes", "nodes")
        if tris > lim.triangles:
            key = "object.patch_nodes" if self.spec.object.patch_nodes > 8.0 else "object.grading_growth"
            raise self._limit(f"the graded mesh would have about {tris:,} triangles", key, "triangles")
        growth = "object.grading_growth" if self.spec.object.grading_growth < 0.25 else "object.patch_nodes"
        self._check_memory(tris, nodes, growth)

    def _check_limits(self) -> None:
        """The stated size limits (:class:`LimitsSpec`), before any work (and before the outline)."""
        o, lim = self.spec.object, self.spec.limits
        if o.nodes > lim.nodes:
            raise self._limit(f"{o.nodes:,} nodes", "object.nodes", "nodes")
        if self.spec.replay.states_per_segment > lim.replay_states:
            raise self._limit(f"{self.spec.replay.states_per_segment:,} states per segment", "replay.states_per_segment",
                              "replay_states")
        if o.kind == "solid":
            tris = self.estimated_triangles()
            key = "object.max_area" if o.max_area is not None else "object.nodes"
            if tris > lim.triangles:
                raise self._limit(f"the mesh would have about {tris:,} triangles", key, "triangles")
            self._check_memory(tris, o.nodes, key)

    def _check_memory(self, triangles: int, boundary_nodes: int, key: str) -> None:
        """The condensation onto the boundary (:class:`fingerlift.fem.mechanics.Condensation`) holds
        a dense block of (about triangles / 2 mesh nodes x 2) x (2 boundary nodes) values."""
        mb = 8.0 * triangles * 2 * boundary_nodes / 1e6
        if mb > self.spec.limits.memory_mb:
            raise self._limit(f"the condensation onto {boundary_nodes:,} boundary nodes would take about {mb:,.0f} MB",
                              key, "memory_mb")

    def _validate_geometry(self) -> None:
        o, g = self.spec.object, self.spec.grasp
        pts = self._raw_outline()
        ext = np.ptp(pts, axis=0)
        self.size = float(ext.max())  # m, largest extent of the object
        if o.kind == "hollow":
            if o.wall is None:
                raise self._error("required for kind = 'hollow'", "object.wall")
            if o.wall >= ext.min() / 5:
                raise self._error(f"wall must be thinner than a fifth of the smaller axis ({ext.min() / 5:.4g} m)", "object.wall")
            for key in ("max_area", "contact_load"):
                if getattr(o, key) is not None:
                    raise self._error("only for kind = 'solid'", f"object.{key}")
            if o.grading:
                raise self._error("only for kind = 'solid'", "object.grading")
            if g.finger_radius is not None:
                raise self._error("only for kind = 'solid'", "grasp.finger_radius")
        else:
            if o.wall is not None:
                raise self._error("only for kind = 'hollow'", "object.wall")
            if g.supports is not None:
                raise self._error("only for kind = 'hollow' (a solid finds its table contacts)", "grasp.supports")
            if g.finger_radius is None:
                raise self._error("required for kind = 'solid'", "grasp.finger_radius")
            if g.finger_radius < MIN_FINGER_RATIO * self.size:
                steps = int(self.size / (MAX_STEP_RADIUS * g.finger_radius))
                raise self._error(f"must be at least {MIN_FINGER_RATIO:g} of the object's size ({MIN_FINGER_RATIO * self.size:.3g} m): "
                                  f"the contact simulation moves a fingertip by at most {MAX_STEP_RADIUS:g} R a step, so a "
                                  f"motion across the object would take about {steps:,} steps", "grasp.finger_radius")
        self._check_stiffness()
        tol_y = 1e-6 * self.size

        # place on the table: supports (hollow) or the lowest node (solid) at y = 0
        if o.kind == "hollow":
            if g.supports is None:
                i_low = int(np.argmin(pts[:, 1]))
                n = len(pts)
                lo_left, lo_right = (i_low - 1) % n, (i_low + 1) % n
                j = lo_left if pts[lo_left, 1] <= pts[lo_right, 1] else lo_right
                flat = np.flatnonzero(pts[:, 1] <= pts[i_low, 1] + tol_y)
                if len(flat) >= 2:  # a flat bottom: its two ends
                    order = flat[np.argsort(pts[flat, 0])]
                    sup = (int(order[0]), int(order[-1]))
                else:
                    sup = tuple(sorted((i_low, j), key=lambda k: pts[k, 0]))
                key = "object"
            else:
                sup = tuple(int(np.argmin(np.hypot(*(pts - np.asarray(p)).T))) for p in g.supports)
                key = "grasp.supports"
            if sup[0] == sup[1]:
                raise self._error("the two supports snap to the same node", key)
            if abs(pts[sup[0], 1] - pts[sup[1], 1]) > tol_y:
                if g.supports is None:  # the lowest point is a single node: a corner the ring balances on
                    low = pts[sup[0]] if pts[sup[0], 1] < pts[sup[1], 1] else pts[sup[1]]
                    raise self._error(f"the ring's lowest point ({low[0]:.4g}, {low[1]:.4g}) is a single corner it would "
                                      "balance on: turn the outline so that it rests on two nodes at the same lowest "
                                      "height (a flat side)", "object")
                raise self._error("the two supports are not at the same height", key)
            base = pts[sup[0], 1]
            if np.any(pts[:, 1] < base - tol_y):
                raise self._error("nodes lie below the supports (the object would sink into the table)", key)
            self.support_nodes = sup
        else:
            base = pts[:, 1].min()
            self.support_nodes = None
        self.outline = pts - np.array([0.0, base])

        tol = 0.05 * ext.min()
        fingers = []
        for k, p in enumerate(g.fingers):
            p = np.asarray(p, dtype=float)
            if geometry.point_segment_distance(p, self.outline) > tol:
                raise self._error(f"finger {k + 1} at ({p[0]:g}, {p[1]:g}) is not on the outline (more than {tol:.3g} m away)", "grasp.fingers")
            fingers.append(int(np.argmin(np.hypot(*(self.outline - p).T))))
        if fingers[0] == fingers[1]:
            raise self._error("the two fingers snap to the same node", "grasp.fingers")
        if self.support_nodes is not None and set(fingers) & set(self.support_nodes):
            raise self._error("a finger snaps to a support node", "grasp.fingers")
        self.finger_nodes = tuple(fingers)
        self.finger_outline, self.finger_outline_nodes = self.outline, self.finger_nodes
        self.grading = None
        # a solid's boundary spacing has no limit against the fingertip radius: node-to-segment
        # contact (fingerlift.solid.contact) keeps a fingertip out of the segments between nodes
        if o.kind == "solid" and o.grading:
            self._grade(base)

    def _dense_shape(self) -> tuple[np.ndarray, tuple]:
        """The true outline, densely sampled in the raw frame, and the indices of its corners."""
        o = self.spec.object
        if o.shape == "ellipse":
            return geometry.ellipse_outline(o.width, o.height, max(16384, 64 * o.nodes)), ()
        v = np.asarray(o.vertices, dtype=float)
        if len(v) >= 2 and np.allclose(v[0], v[-1]):
            v = v[:-1]
        v = geometry.ensure_ccw(v)
        return v, tuple(range(len(v)))

    def _grade(self, base: float) -> None:
        """Replace the solid's outline by one graded toward the fingers and the table contact."""
        from .constants import GRAVITY
        from .fem.solid import Grading, effective_radius, graded_outline, hertz_half_width, outline_curvature

        o, m, g = self.spec.object, self.spec.material, self.spec.grasp
        shape, corners = self._dense_shape()
        shape = shape - np.array([0.0, base])
        coarse = float(np.hypot(*(np.roll(self.outline, -1, axis=0) - self.outline).T).mean())
        weight = m.density * GRAVITY * o.depth * abs(geometry.signed_area(self.outline))
        load = weight if o.contact_load is None else o.contact_load
        low = int(np.argmin(shape[:, 1]))
        points = np.vstack([self.outline[list(self.finger_nodes)], shape[low]])
        # curvature of the true shape at each point (nearest dense node; zero on polygon edges)
        near = [int(np.argmin(np.hypot(*(shape - p).T))) for p in points]
        curv = np.maximum(outline_curvature(shape, np.array(near)), 0.0) if not corners else np.zeros(3)
        radii = [effective_radius(g.finger_radius, curv[k], self.size) for k in range(2)]
        radii.append(effective_radius(np.inf, curv[2], self.size))
        a = np.array([hertz_half_width(load, r, m.young, o.depth) for r in radii])
        self.grading = Grading(points, a, o.patch_nodes, o.grading_extent, o.grading_growth, coarse)
        self._check_graded_limits()  # before the graded outline is built: it may be what is too large
        nodes, fixed = graded_outline(shape, self.grading, corners)
        shift = nodes[:, 1].min()
        self.outline = nodes - np.array([0.0, shift])
        self.finger_nodes = (int(fixed[0]), int(fixed[1]))
        self.coarse_spacing = coarse

    def dimensionless_stiffness(self) -> float:
        """E h^3 / (rho g L^4) for a ring, E / (rho g L) for a solid, L the largest extent (m)."""
        o, m = self.spec.object, self.spec.material
        weight_stress = m.density * GRAVITY * self.size  # Pa
        if o.kind == "hollow":
            return m.young / weight_stress * (o.wall / self.size) ** 3
        return m.young / weight_stress

    def linear_sag(self) -> float:
        """The largest displacement (m) of a ring's linear resting state on its two supports
        (:func:`fingerlift.fem.rest.ring_rest`), the measure of :data:`SAG_LIMIT`."""
        from .fem.rest import ring_rest

        obj = self.build_object()
        rest = ring_rest(obj.stiffness(), obj.gravity(), self.support_nodes)
        return float(np.abs(rest.displacement).max())

    def rest_warning(self) -> str | None:
        """A warning when a ring's linear resting state lies far outside the linear range: its
        sag (:meth:`linear_sag`) above :data:`SAG_LIMIT` of its size; None otherwise (and for
        solids). Computed on demand (one solve of the ring), not when the scenario is read."""
        if self.kind != "hollow":
            return None
        sag = self.linear_sag()
        if sag <= SAG_LIMIT * self.size:
            return None
        m = self.spec.material
        return (f"warning: material.young = {m.young:g} Pa is too soft for this ring: its linear resting state sags by "
                f"{sag:.3g} m, {sag / self.size:.3g} times its size L = {self.size:.3g} m (the linear range ends about "
                f"{SAG_LIMIT:g} L): linear mechanics, and every verdict on it, says little about this ring")

    def planner_warning(self) -> str | None:
        """A warning for a planner key that the chosen backend ignores (``algorithm`` names an OMPL
        planner; the 'rrt' backend is the paper's RRT), None otherwise."""
        p = self.spec.planner
        if p.backend == "rrt" and p.algorithm != type(p).model_fields["algorithm"].default:
            return (f"warning: planner.algorithm = {p.algorithm!r} is for backend = 'ompl' only; the 'rrt' backend "
                    "(the paper's RRT) ignores it")
        return None

    def _check_stiffness(self) -> None:
        """Refuse materials absurdly soft or stiff for the object's size (:data:`STIFFNESS_RANGE`)."""
        o, m = self.spec.object, self.spec.material
        value = self.dimensionless_stiffness()
        lo, hi = STIFFNESS_RANGE[o.kind]
        if not (lo <= value <= hi) or not math.isfinite(value):
            word = "soft" if not value >= lo else "stiff"
            raise self._error(f"young = {m.young:g} Pa with density = {m.density:g} kg/m^3 is too {word} for the object: "
                              f"the dimensionless stiffness {STIFFNESS_NAME[o.kind]} = {value:.3g} (L = {self.size:.3g} m) "
                              f"must lie in [{lo:g}, {hi:g}]", "material")

    # -- the object ---------------------------------------------------------------
    @cached_property
    def _object(self):
        o, m = self.spec.object, self.spec.material
        if self.kind == "hollow":
            from .fem.ring import RingObject

            return RingObject(np.asarray(self.outline, float), m.young, m.density, o.wall, o.depth)
        from .fem.solid import SolidObject

        grading = getattr(self, "grading", None)
        max_area, size = o.max_area, None
        if grading is not None:
            size = grading.spacing_at
            if max_area is None:
                max_area = float(np.sqrt(3.0) / 4.0 * grading.coarse**2)  # the coarse spacing's
        return SolidObject.from_outline(self.outline, m.young, m.poisson, m.density, o.depth, max_area, size)

    def build_object(self):
        """The FEM object: a :class:`~fingerlift.fem.ring.RingObject` or a :class:`~fingerlift.fem.solid.SolidObject`."""
        return self._object


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        The file is unreadable, not TOML, or has an invalid or unknown value; the
        message names the file and the key.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"cannot read file ({exc.strerror or exc})", source=str(path)) from None
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark (editors on Windows write one) is not TOML's
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"not a UTF-8 text file (byte {exc.start}: {exc.reason})", source=str(path)) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"invalid TOML ({str(exc).splitlines()[0]})", source=str(path)) from None
    return Scenario.from_dict(data, source=str(path))


# -- 3-D objects (kind = "solid3d") ---------------------------------------------------------------
Point3 = tuple[Coord, Coord, Coord]
Length = Annotated[float, Field(strict=True, gt=0, le=MAX_LENGTH)]
Axis = Literal["x", "y", "z"]


class Object3DSpec(_Strict):
    """``[object]`` of a 3-D object (``kind = "solid3d"``): a primitive shape or a surface mesh
    filled with linear elastic tetrahedra (all lengths in m)."""

    kind: Literal["solid3d"] = Field(description="solid3d: a tetrahedral 3-D solid")
    shape: Literal["box", "ellipsoid", "cylinder", "capsule", "mesh"] = Field(
        description="box or ellipsoid (give size), cylinder or capsule (give radius, length, axis), or mesh (give file)")
    size: tuple[Length, Length, Length] | None = Field(
        default=None, description="box: full extents along x, y, z; ellipsoid: full axes (m)")
    radius: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH, description="cylinder, capsule: radius (m)")
    length: float | None = Field(
        strict=True, default=None, gt=0, le=MAX_LENGTH,
        description="cylinder, capsule: length along axis, a capsule's hemispherical ends included (m)")
    axis: Axis | None = Field(default=None, description="cylinder, capsule: the axis; default z (lying on the table)")
    wall: float | None = Field(
        strict=True, default=None, gt=0, le=MAX_LENGTH,
        description="cylinder with axis y: a cup open at the top, walls and bottom this thick (m)")
    file: str | None = Field(default=None, description="mesh: a closed STL, OBJ or PLY surface, relative to the scenario file")
    scale: float | None = Field(strict=True, default=None, gt=0, le=1e6,
                                description="mesh: multiply the file's coordinates (0.001: millimetres to metres); default 1")
    up: Literal["y", "z"] | None = Field(default=None, description="mesh: the file's up axis, turned to y; default y")
    repair: bool = Field(
        strict=True, default=False,
        description="mesh: drop degenerate and repeated triangles, orient consistently and close holes instead of refusing them")
    order: int = Field(strict=True, default=1, ge=1, le=2, description="tetrahedra: 1 (4 nodes) or 2 (10 nodes: for thin walls, which lock with 1)")
    max_edge: float | None = Field(strict=True, default=None, gt=0, le=MAX_LENGTH,
                                   description="largest tetrahedron edge; default a tenth of the largest extent (m)")
    grading: bool = Field(
        strict=True, default=False,
        description="grade the mesh toward the fingertips' contact points and (a round bottom) the table's, to a fine "
                    "edge 2 a / patch_nodes from the Hertz contact radius a = (3 P R* / (4 E*))^(1/3) of each contact, "
                    "P = contact_load, 1/R* = 1/finger_radius + 1/(the object's radius of curvature there), "
                    "E* = E / (1 - nu^2)")
    patch_nodes: float = Field(default=4.0, ge=1, le=1000, description="with grading: edges across the expected contact diameter 2 a")
    grading_extent: float = Field(default=2.0, ge=0, le=1000,
                                  description="with grading: the fine edge holds within this many contact radii a of each contact point")
    grading_growth: float = Field(default=0.3, gt=0, le=1000,
                                  description="with grading: beyond, the edge grows by this many metres per metre of distance")
    contact_load: float | None = Field(default=None, gt=0,
                                       description="with grading: the normal load (N) of the Hertz estimate; default the object's weight")


class Grasp3DSpec(_Strict):
    """``[grasp]`` of a 3-D object: friction, safety factor and the two fingertips."""

    mu: float = Field(strict=True, ge=0, le=100, description="finger friction coefficient")
    kappa: float = Field(strict=True, gt=0, le=1, description="safety factor on the friction cone")
    fingers: tuple[Point3, Point3] = Field(
        description="two points [[x, y, z], [x, y, z]] on or near the surface (within 5 % of the smallest extent), in the placed frame (m)")
    finger_radius: float = Field(strict=True, gt=0, le=MAX_LENGTH,
                                 description="fingertip radius, at most half the object's largest extent (m)")
    finger_shape: Literal["sphere", "cylinder"] = Field(
        default="sphere", description="rigid fingertips: spheres, or cylinders along finger_axis (a 2-D fingertip extruded)")
    finger_axis: Axis = Field(default="z", description="finger_shape = 'cylinder': the cylinders' axis")


class Limits3DSpec(_Strict):
    """``[limits]`` of a 3-D object: the largest problem a run accepts, checked before any meshing.

    Each limit refuses, with a message naming it, a scenario that would take minutes and
    gigabytes; raise it here to run such a scenario anyway.
    """

    nodes: int = Field(strict=True, default=30_000, ge=8, description="most nodes of the tetrahedral mesh (estimated before meshing, checked after)")
    tetrahedra: int = Field(strict=True, default=200_000, ge=1,
                            description="most tetrahedra (estimated from the volume and the mesh-size keys before meshing, checked after)")
    surface_triangles: int = Field(strict=True, default=500_000, ge=4,
                                   description="mesh: most triangles of the surface file, as its header declares")
    file_bytes: int = Field(strict=True, default=100_000_000, ge=1, description="mesh: largest surface file, in bytes")
    replay_states: int = Field(strict=True, default=1000, ge=2, description="most [replay] states_per_segment")


class Scenario3DModel(ScenarioModel):
    """A whole scenario file of a 3-D object: the 2-D sections, with the 3-D object, grasp and limits."""

    object: Object3DSpec
    grasp: Grasp3DSpec
    limits: Limits3DSpec = Limits3DSpec()


SECTIONS_3D = {"object": Object3DSpec, "material": MaterialSpec, "grasp": Grasp3DSpec, "planner": PlannerSpec,
               "replay": ReplaySpec, "mechanics": MechanicsSpec, "limits": Limits3DSpec}

#: keys of Object3DSpec that only some shapes take
SHAPE_KEYS = {"box": {"size"}, "ellipsoid": {"size"}, "cylinder": {"radius", "length", "axis", "wall"},
              "capsule": {"radius", "length", "axis"}, "mesh": {"file", "scale", "up"}}
#: finger points farther from the surface than this fraction of the smallest extent are refused
FINGER_TOL = 0.05


def is_3d(data) -> bool:
    """Whether parsed scenario data describe a 3-D object (``[object] kind = "solid3d"``)."""
    return isinstance(data, dict) and isinstance(data.get("object"), dict) and data["object"].get("kind") == "solid3d"


class Scenario3D(Scenario):
    """A validated scenario of a 3-D object, placed on the table (x, z centred on 0, min y = 0).

    Built by :func:`load_scenario` or :meth:`Scenario.from_dict` when ``[object] kind =
    "solid3d"``. Validation reads the keys, a mesh file's header against ``[limits]`` and then
    its surface (checked by :func:`fingerlift.fem.mesh3d.check_surface`), and places the
    fingertips; meshing waits for :meth:`build_object`.

    Attributes
    ----------
    shape : Shape3D or None
        The primitive, or None for a mesh.
    surface : (points, triangles) or None
        A mesh file's checked surface in the table frame (m).
    size : float
        Largest extent (m).
    finger_points, finger_normals, finger_centres : (2, 3) ndarray
        Each finger's contact point on the undeformed surface, the outward normal there and
        the fingertip centre, contact point + finger_radius * normal (m).
    size_field : SizeField
        The mesh size function (max_edge, grading).
    """

    def __init__(self, spec: Scenario3DModel, source: str | None = None):
        self.spec = spec
        self.source = source
        self.support_nodes = None
        self._validate_3d()

    @classmethod
    def from_dict(cls, data: dict, source: str | None = None) -> "Scenario3D":
        try:
            spec = Scenario3DModel.model_validate(data)
        except ValidationError as exc:
            errors = exc.errors()
            err = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
            loc = err["loc"]
            if err["type"] == "extra_forbidden" and len(loc) == 2 and loc[0] in SECTIONS_3D:
                key = _dotted(loc)
                hint = difflib.get_close_matches(str(loc[-1]), list(SECTIONS_3D[loc[0]].model_fields), n=1, cutoff=0.6)
                error = ScenarioError(f"unknown key {key}" + (f"; did you mean {hint[0]}?" if hint else ""), source=source)
                error.key = key
                raise error from None
            raise _first_error(exc, source) from None
        return cls(spec, source=source)

    @property
    def kind(self) -> str:
        return "solid3d"

    # -- validation -------------------------------------------------------------
    def _validate_3d(self) -> None:
        from .fem.mesh3d import Shape3D

        o, lim = self.spec.object, self.spec.limits
        for key in sorted(set().union(*SHAPE_KEYS.values()) - SHAPE_KEYS[o.shape]):
            if getattr(o, key) is not None:
                raise self._error(f"not a key of shape = {o.shape!r}", f"object.{key}")
        if o.repair and o.shape != "mesh":
            raise self._error("only for shape = 'mesh'", "object.repair")
        if self.spec.replay.states_per_segment > lim.replay_states:
            raise self._limit(f"{self.spec.replay.states_per_segment:,} states per segment", "replay.states_per_segment",
                              "replay_states")
        self.surface = None
        if o.shape in ("box", "ellipsoid"):
            if o.size is None:
                raise self._error(f"required for shape = {o.shape!r}", "object.size")
            self.shape = Shape3D(o.shape, tuple(o.size))
        elif o.shape in ("cylinder", "capsule"):
            for key in ("radius", "length"):
                if getattr(o, key) is None:
                    raise self._error(f"required for shape = {o.shape!r}", f"object.{key}")
            if o.shape == "capsule" and o.length <= 2 * o.radius:
                raise self._error("a capsule's length must exceed its diameter (its ends are hemispheres)", "object.length")
            axis = o.axis or "z"
            if o.wall is not None:
                if axis != "y":
                    raise self._error("a cup (wall) stands upright: give axis = 'y'", "object.wall")
                if o.wall >= min(o.radius, o.length) / 2:
                    raise self._error("must be thinner than half the radius and half the length", "object.wall")
            self.shape = Shape3D(o.shape, radius=o.radius, length=o.length, axis=axis, wall=o.wall)
        else:
            if o.file is None:
                raise self._error("required for shape = 'mesh'", "object.file")
            self.shape = None
            self.surface = self._read_surface()
        ext = self.shape.extents if self.shape is not None else np.ptp(self.surface[0], axis=0)
        self.extents = np.asarray(ext, float)
        self.size = float(self.extents.max())
        self._check_stiffness3d()
        self._place_fingers()
        self._size_field()

    def _read_surface(self):
        from .fem.mesh3d import SANE_EXTENT, MeshError, check_surface, read_surface, surface_header

        o, lim = self.spec.object, self.spec.limits
        path = Path(o.file)
        if not path.is_absolute() and self.source is not None:
            path = Path(self.source).parent / path
        src = str(path)
        if not path.is_file():
            raise ScenarioError("no such file", key="object.file", source=src)
        header = surface_header(path, lim.file_bytes)
        if header.triangles > lim.surface_triangles:
            raise LimitError(f"the surface has {header.triangles:,} triangles, above the limit of "
                             f"{lim.surface_triangles:,} ([limits] surface_triangles; raise it to allow this)",
                             key="object.file", source=src)
        if header.bytes > lim.file_bytes:
            raise LimitError(f"{header.bytes:,} bytes, above the limit of {lim.file_bytes:,} ([limits] file_bytes; "
                             "raise it to allow this)", key="object.file", source=src)
        points, tris = read_surface(path, header)
        points, tris, self.surface_report = check_surface(points, tris, src, repair=o.repair)
        points = points * (o.scale or 1.0)
        if o.up == "z":  # the file's z up: turn about x by -90 degrees, (x, y, z) -> (x, z, -y)
            points = np.column_stack([points[:, 0], points[:, 2], -points[:, 1]])
        lo, hi = points.min(axis=0), points.max(axis=0)
        points = points - np.array([(lo[0] + hi[0]) / 2, lo[1], (lo[2] + hi[2]) / 2])
        extent = float((hi - lo).max())
        if not SANE_EXTENT[0] <= extent <= SANE_EXTENT[1]:
            raise MeshError(f"the object's largest extent is {extent:.4g} m, outside [{SANE_EXTENT[0]:g}, "
                            f"{SANE_EXTENT[1]:g}] m: is object.scale right?", key="object.scale", source=src)
        return points, tris

    def dimensionless_stiffness(self) -> float:
        """E / (rho g L), L the largest extent (m), as for a 2-D solid."""
        m = self.spec.material
        return m.young / (m.density * GRAVITY * self.size)

    def _check_stiffness3d(self) -> None:
        m = self.spec.material
        value = self.dimensionless_stiffness()
        lo, hi = STIFFNESS_RANGE["solid"]
        if not lo <= value <= hi:
            word = "soft" if value < lo else "stiff"
            raise self._error(f"young = {m.young:g} Pa with density = {m.density:g} kg/m^3 is too {word} for the object: "
                              f"E / (rho g L) = {value:.3g} (L = {self.size:.3g} m) must lie in [{lo:g}, {hi:g}]", "material")

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of points (k, 3) to the undeformed surface, negative inside."""
        from .fem.mesh3d import surface_distance

        points = np.atleast_2d(np.asarray(points, float))
        if self.shape is not None:
            return self.shape.distance(points)
        return surface_distance(*self.surface, points)

    def _place_fingers(self) -> None:
        g = self.spec.grasp
        if 2 * g.finger_radius > self.size:
            raise self._error(f"the fingertip (diameter {2 * g.finger_radius:.4g} m) is larger than the object "
                              f"(largest extent {self.size:.4g} m)", "grasp.finger_radius")
        tol = FINGER_TOL * float(self.extents.min())
        eps = 1e-4 * self.size
        pts, normals = [], []
        for k, p in enumerate(g.fingers):
            p = np.asarray(p, float)
            d = float(self.distance(p)[0])
            where = f"finger {k + 1} at ({p[0]:g}, {p[1]:g}, {p[2]:g})"
            if d < -tol:
                raise self._error(f"{where} is inside the object, {-d:.3g} m below its surface (more than {tol:.3g} m)",
                                  "grasp.fingers")
            if d > tol:
                raise self._error(f"{where} is not on the surface ({d:.3g} m away, more than {tol:.3g} m)", "grasp.fingers")
            q = p
            for _ in range(4):  # project along the distance's gradient
                grad = np.array([(self.distance(q + eps * e)[0] - self.distance(q - eps * e)[0]) / (2 * eps)
                                 for e in np.eye(3)])
                n = grad / np.linalg.norm(grad)
                q = q - float(self.distance(q)[0]) * n
            pts.append(q)
            normals.append(n)
        self.finger_points, self.finger_normals = np.array(pts), np.array(normals)
        self.finger_centres = self.finger_points + g.finger_radius * self.finger_normals
        if np.linalg.norm(self.finger_centres[0] - self.finger_centres[1]) < 2 * g.finger_radius:
            raise self._error("the two fingertips overlap", "grasp.fingers")
        if g.finger_shape == "sphere":
            for k, c in enumerate(self.finger_centres):
                if self.distance(c)[0] < (1 - 1e-2) * g.finger_radius:
                    raise self._error(f"fingertip {k + 1} (radius {g.finger_radius:g} m) placed on the surface there "
                                      "cuts into the object elsewhere (a hollow narrower than the fingertip)",
                                      "grasp.finger_radius")

    def _size_field(self) -> None:
        from .fem.mesh3d import SizeField, hertz_radius

        o, m, g, lim = self.spec.object, self.spec.material, self.spec.grasp, self.spec.limits
        max_edge = o.max_edge if o.max_edge is not None else self.size / 10
        points, fine, extent = [], [], []
        if o.grading:
            volume = self.shape.volume if self.shape is not None else self._surface_volume()
            load = o.contact_load if o.contact_load is not None else m.density * GRAVITY * volume
            contacts = [(q, g.finger_radius) for q in self.finger_points]
            contacts += [(q, math.inf) for q in (self.shape.lowest_points() if self.shape is not None else [])]
            for q, r_finger in contacts:
                r_obj = self.shape.curvature_radius(q) if self.shape is not None else self.size / 2
                inv = (0 if math.isinf(r_finger) else 1 / r_finger) + (0 if math.isinf(r_obj) else 1 / r_obj)
                if inv == 0:
                    continue  # flat on flat: the patch is the face
                a = hertz_radius(load, 1 / inv, m.young, m.poisson)
                points.append(q)
                fine.append(min(max_edge, 2 * a / o.patch_nodes))
                extent.append(o.grading_extent * a)
        self.size_field = SizeField(max_edge, np.array(points).reshape(-1, 3), np.array(fine), np.array(extent),
                                    o.grading_growth)
        volume = self.shape.volume if self.shape is not None else self._surface_volume()
        tets = self.size_field.estimated_tets(volume)
        key = "object.max_edge" if o.max_edge is not None else "object"
        if tets > lim.tetrahedra:
            raise self._limit3d(f"the mesh would have about {tets:,.0f} tetrahedra", key, "tetrahedra")
        nodes = self.estimated_nodes(tets)
        if nodes > lim.nodes:
            raise self._limit3d(f"the mesh would have about {nodes:,.0f} nodes", key, "nodes")

    def estimated_nodes(self, tets: float) -> float:
        """About how many nodes ``tets`` tetrahedra have: a fifth (P1) or 1.4 times (P2) as many,
        as measured on gmsh's meshes."""
        return tets / 5 if self.spec.object.order == 1 else 1.4 * tets

    def _surface_volume(self) -> float:
        p, t = self.surface
        q = p[t]
        return float(np.einsum("ij,ij->i", q[:, 0], np.cross(q[:, 1], q[:, 2])).sum() / 6)

    def _limit3d(self, message: str, key: str, limit: str) -> LimitError:
        value = getattr(self.spec.limits, limit)
        return LimitError(f"{message}, above the limit of {value:,} ([limits] {limit}; raise it to allow this)",
                          key=key, source=self.source)

    # -- the object ---------------------------------------------------------------
    @cached_property
    def _object(self):
        from .fem.mesh3d import tetrahedralize
        from .fem.solid3d import Solid3D

        o, m, lim = self.spec.object, self.spec.material, self.spec.limits
        src = self.source if self.shape is not None else str(o.file)
        vertices, tets = tetrahedralize(self.size_field, shape=self.shape, surface=self.surface, source=src,
                                        key="object" if self.shape is not None else "object.file")
        if len(tets) > lim.tetrahedra:
            raise self._limit3d(f"the mesh has {len(tets):,} tetrahedra", "object.max_edge", "tetrahedra")
        obj = Solid3D.from_tets(vertices, tets, m.young, m.poisson, m.density, order=o.order)
        if obj.n > lim.nodes:
            raise self._limit3d(f"the mesh has {obj.n:,} nodes", "object.max_edge", "nodes")
        return obj

    def build_object(self):
        """The :class:`~fingerlift.fem.solid3d.Solid3D` (meshed on first call, then cached)."""
        return self._object
