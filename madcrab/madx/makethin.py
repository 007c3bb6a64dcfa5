"""SELECT, FLAG=MAKETHIN and MAKETHIN, as MAD-X 5.09 slices a sequence (mad_mkthin.cpp):
the commands of :class:`~madcrab.madx.interpreter.Interpreter`, as a mixin.

MAKETHIN replaces the definition of a sequence by its sliced one, so that a later USE
expands the thin sequence. The rules, read in MAD-X's source (routine names given):

- Slices per element definition (``set_selected_elements``): without any
  ``SELECT, FLAG=MAKETHIN`` an element keeps its own ``slice`` (default 1) and
  ``thick``; with some, every element is set to 1 slice, not thick, then each SELECT in
  order sets ``slice`` and ``thick`` of the elements that pass its CLASS and PATTERN (in
  its RANGE of the USEd sequence, if given). A SELECT without SLICE takes the last
  SLICE given before it; THICK is false unless given. MAKECONSISTENT gives a child and
  its parent the larger of their slice numbers.
- The sequence must have REFER=CENTRE, else MAD-X ignores MAKETHIN (a warning).
- Per node (``slice_node``): a zero-length element and a MATRIX are kept, a DRIFT is
  dropped (the drifts are made again), 0 slices keeps the element thick.
  QUADRUPOLE, SEXTUPOLE, OCTUPOLE, SBEND, RBEND, SOLENOID, ELSEPARATOR are translated
  (``slice_node_translate``); any other class with 2 or more slices gets copies of its
  class at both ends (COLLIM positions, ``slice_node_default``), one slice a copy at its
  centre (``copy_thin``): length 0, ``lrad = l / n``, ``kick hkick vkick chkick cvkick``
  divided by ``n``.
- Thin magnets (``create_thin_slices``): MULTIPOLEs with ``knl = (k0 l, k1 l, k2 l,
  k3 l) / n`` and ``ksl`` from ``k0s ... k3s`` alike, ``lrad = l / n``, the TILT kept;
  a bend's ``knl[0]`` is ``angle / n`` (its ``k0 l / n`` if ``k0`` is given and not 0,
  then with ``angle = angle / n`` where ``k0 l`` differs from the angle). An RBEND is
  first made an SBEND of the arc length (option RBARC) with ``e1, e2 + angle/2``
  (``sbend_from_rbend``). SOLENOID: thin solenoids with ``ksi = ks l / n``
  (``create_thin_solenoid``). ELSEPARATOR: thin separators with ``ex_l = ex l / n``,
  ``ey_l = ey l / n`` (``create_thin_elseparator``), which MAD-X 5.09's TWISS passes as
  if absent (tmsep has no map without length, measured) and madcrab too.
- Positions (``at_shift``) from the centre, in units of the length, slice ``i`` of
  ``n``: TEAPOT (default) ``n (n + 1 - 2i) / (2 (1 - n^2))``, SIMPLE ``(2i - 1) / (2n) -
  1/2``, COLLIM ``(i - 1) / (n - 1) - 1/2``, HYBRID SIMPLE for ``n > 4`` else TEAPOT; 0
  for one slice. With ``n > 1`` a MARKER of the element's name is placed at the centre,
  before slice ``n // 2 + 1``; the slices are named ``name..i`` (one slice: ``name``).
- MAKEDIPEDGE (default true, ``create_bend_dipedge_element``): a bend gets DIPEDGEs
  ``name_den`` at its entry (``h = angle / l``, ``e1``, ``fint``) and ``name_dex`` at its
  exit (``e1 = e2``, ``fint = fintx`` if given, else ``fint``), with its ``hgap`` and
  ``tilt``, unless KILL_ENT_FRINGE / KILL_EXI_FRINGE; the bend itself loses its fringe
  attributes. Without it the thin bend has no edges.
- SLICE does not reach MONITOR, INSTRUMENT, PLACEHOLDER, RFCAVITY, MULTIPOLE, MATRIX,
  NLLENS, SROTATION (no SLICE attribute in MAD-X 5.09, measured): one thin copy each.
- THICK=true (quadrupole, bend, solenoid: the classes with a THICK attribute;
  ``create_thick_slice``): ``n`` thick pieces
  ``name_en``, ``name_bo`` (``n - 2`` of them), ``name_ex`` of fractions ``delta, Delta,
  ..., delta`` of the length (TEAPOT ``delta = 1 / (2 n)``, ``Delta = (n - 1) /
  (n (n - 2))``; otherwise ``delta = 1 / (2 (n - 1))``, ``Delta = 1 / (n - 1)``; two
  halves for ``n = 2``); a bend's entry piece keeps ``e1`` (``fintx = 0``, exit fringe
  killed), its exit piece ``e2``, its body none. One thick slice keeps a quadrupole or
  solenoid; a bend becomes one body piece ``name_bo`` without fringe fields (MAD-X
  5.09, measured).
- MAKEENDMARKERS: markers ``name_mken``, ``name_mkex`` at the ends of a sliced element.

madcrab keeps the strengths as expressions of the thick element's (``knl := k1 * l /
n``), so that ``Lattice.vars`` reaches the slices as in MAD-X; the positions are numbers
(MAD-X keeps them as expressions of ``at`` and ``l``). Nested sequences are sliced as
one flat sequence. Not done: wire collimators.
"""

from __future__ import annotations

from ..elements import element_class
from ..errors import MadxError, MadxNameError, MadxUnsupportedError
from . import ast as A
from ._session import ElemDef, _name_arg, select_criteria
from .dictionary import element_keywords
from .evaluator import Deferred
from .sequence import Placement

#: the classes MAD-X slices into thin magnets (``element_to_slice_and_tanslate``)
TRANSLATED = frozenset({"elseparator", "octupole", "quadrupole", "rbend", "sbend",
                        "sextupole", "solenoid"})
#: attributes a slice does not copy from its thick element (MaTh::DoNotCopy; ``at`` and
#: ``from`` are madcrab's record of the placement)
DO_NOT_COPY = frozenset({"l", "lrad", "slot_id", "assembly_id", "slice", "comments",
                         "at", "from"})
#: a bend's fringe-field attributes, moved to its dipedges (MaTh::FringePar)
FRINGE = ("e1", "e2", "fint", "fintx", "h1", "h2", "hgap")
#: attributes divided by the number of slices of a passive element
#: (``slice_attributes_to_slice``)
SLICED_ATTRIBUTES = ("kick", "hkick", "vkick", "chkick", "cvkick", "current")
#: classes without MAD-X's SLICE attribute (measured in MAD-X 5.09): always one thin
#: copy (a MATRIX kept), whatever a SELECT says
NO_SLICE = frozenset({"monitor", "hmonitor", "vmonitor", "blmonitor", "instrument",
                      "placeholder", "rfcavity", "matrix", "nllens", "multipole",
                      "srotation", "xrotation", "yrotation", "translation", "changeref",
                      "marker", "drift", "dipedge"})
#: classes with MAD-X's THICK attribute: the only ones a SELECT's THICK reaches
THICK_CLASSES = frozenset({"quadrupole", "sbend", "rbend", "solenoid"})
STYLES = ("teapot", "simple", "collim", "hybrid")
_EPS = 1e-15


def at_shift(n: int, i: int, style: str) -> float:
    """Position of thin slice ``i`` (1..n) of ``n`` from the element's centre, in units
    of its length (MAD-X's ``at_shift``: teapot, simple, collim, hybrid)."""
    if n <= 1:
        return 0.0
    if style == "hybrid":
        style = "simple" if n > 4 else "teapot"
    if style == "teapot":
        return 0.5 * n * (1 - 2 * i + n) / (1.0 - n * n)
    if style == "simple":
        return (2.0 * i - 1) / (2.0 * n) - 0.5
    return (i - 1.0) / (n - 1.0) - 0.5   # collim


def thick_fractions(n: int, teapot: bool) -> tuple[float, float]:
    """``(delta, Delta)``: the length fractions of the end pieces and of each body piece
    of ``n`` thick slices (MAD-X's SliceDistPos with ``n - 1`` cuts)."""
    cuts = n - 1
    if cuts <= 1:
        return 0.5, 0.0
    if teapot:
        return 1.0 / (2 * (1 + cuts)), cuts / (cuts * cuts - 1.0)
    return 1.0 / (2.0 * cuts), 1.0 / cuts


def thin_name(name: str, i: int, n: int) -> str:
    """``name..i``; the element's own name for a single slice (make_thin_name)."""
    return name if n == 1 else f"{name}..{i}"


# ---------------------------------------------------------------- expressions of values
def _expr(v: object) -> object:
    return v.expr if type(v) is Deferred else v


def _value(v: object, pos) -> object:
    """A number stays a number; an expression becomes a deferred value."""
    return v if isinstance(v, (float, int, bool, str, list)) else Deferred(v, pos)


def _times(a: object, b: object) -> object:
    """``a * b`` of numbers or expression trees, folded when both are numbers."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) * float(b)
    return A.BinOp("*", a, b)


def _over(a: object, n: float) -> object:
    if n == 1:
        return a
    if isinstance(a, (int, float)):
        return float(a) / n
    return A.BinOp("/", a, float(n))


def _plus(a: object, b: object) -> object:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) + float(b)
    return A.BinOp("+", a, b)


class MakethinCommands:
    """SELECT, FLAG=MAKETHIN and MAKETHIN (see the module docstring)."""

    # ------------------------------------------------------------------ selection
    def _makethin_reset(self) -> None:
        #: the MAKETHIN selections (dicts of class, pattern, range, full, slice, thick)
        self.makethin_select: list[dict] = []

    def makethin_select_cmd(self, st: A.Command) -> None:
        """SELECT, FLAG=MAKETHIN (MAD-X store_select: CLEAR forgets the selections)."""
        selects = self.makethin_select
        args = {a.name: a for a in st.args if a.name}
        if "clear" in args and args["clear"].value is not False:
            selects.clear()
            return
        sel = select_criteria(args, lambda msg: self.error(MadxError, msg, st.pos))
        sel["pos"] = st.pos
        if "full" in args and args["full"].value is not False:
            sel["full"] = True
        if "slice" in args:
            sel["slice"] = int(self.ev.eval_number(args["slice"].value, st.pos))
        if "thick" in args:
            v = args["thick"].value
            sel["thick"] = bool(v if isinstance(v, bool) else self.ev.eval(v))
        selects.append(sel)

    def _slicing(self) -> dict[int, tuple[int, bool]]:
        """``id(definition) -> (slices, thick)`` of every element definition, as
        MAD-X's set_selected_elements leaves them (module docstring)."""
        defs = list(self.elements.values())
        selects = self.makethin_select
        out: dict[int, tuple[int, bool]] = {}
        if not selects or self.used is None:
            if selects:
                self.warn("SELECT, FLAG=MAKETHIN without a USEd sequence: ignored (as MAD-X"
                          " does); the elements keep their own SLICE", None, MadxNameError)
            for d in defs:
                out[id(d)] = (self._own_slices(d), bool(self._own(d, "thick", False)))
            return out
        for d in defs:
            out[id(d)] = (1, False)
        node_defs = None
        slices = 1   # MAD-X: a SELECT without SLICE takes the last one given
        for sel in selects:
            slices = sel.get("slice", slices)
            thick = sel.get("thick", False)
            if "range_text" in sel and not sel.get("full"):
                if node_defs is None:
                    saved = self._drift_count   # the lattice's drifts keep their names
                    try:
                        nodes, node_defs = self.expand(self.used)
                    finally:
                        self._drift_count = saved
                chosen = [node_defs[i] for i in self._error_range(sel, nodes, node_defs)
                          if node_defs[i] is not None]
            else:
                chosen = defs
            for d in chosen:
                cls, pat = sel.get("class"), sel.get("pattern")
                if cls is not None and not self._error_class(d, cls):
                    continue
                if pat is not None and not pat.search(d.name):
                    continue
                out[id(d)] = (slices, thick)
        return out

    def slices_of(self, d: ElemDef, slicing: dict) -> tuple[int, bool]:
        """``(slices, thick)`` of definition ``d`` (get_slices_from_elem, thick_fl)."""
        if d.base in NO_SLICE:
            return 1, False
        n, thick = slicing.get(id(d)) or (self._own_slices(d), False)
        return n, thick and d.base in THICK_CLASSES

    def _own(self, d: ElemDef, attr: str, default):
        v = d.attrs.get(attr, default)
        if type(v) is Deferred:
            v = self.ev.eval(v.expr)
        return v

    def _own_slices(self, d: ElemDef) -> int:
        v = self._own(d, "slice", 1.0)
        try:
            return int(v)
        except (TypeError, ValueError):
            return 1

    def _consistent(self, slicing: dict) -> None:
        """MAKECONSISTENT: child and parent get the larger slice number (the child's
        thick flag goes to the parent; MAD-X force_consistent_slices)."""
        for d in self.elements.values():
            p = self.elements.get(d.parent or "")
            if p is None or p is d:
                continue
            (nc, tc), (np_, _) = slicing[id(d)], slicing.get(id(p), (1, False))
            if nc != np_:
                n = max(nc, np_)
                slicing[id(d)] = (n, tc)
                slicing[id(p)] = (n, tc)

    # ------------------------------------------------------------------ the command
    def cmd_makethin(self, st: A.Command) -> None:
        """MAKETHIN, SEQUENCE=s, STYLE=..., MAKEDIPEDGE=..., MAKECONSISTENT=...,
        MAKEENDMARKERS=...: slice sequence ``s`` (module docstring)."""
        opts = {"style": "teapot", "makedipedge": True, "makeconsistent": False,
                "makeendmarkers": False}
        name = None
        for a in st.args:
            if a.name in ("sequence", None) and a.value is not True:
                name = _name_arg(a)
            elif a.name == "style":
                opts["style"] = _name_arg(a)
            elif a.name in ("makedipedge", "makeconsistent", "makeendmarkers"):
                v = a.value
                opts[a.name] = bool(v if isinstance(v, bool) else self.ev.eval(v))
            elif a.name not in ("moreexpressions", "minimizeparents"):
                self.warn(f"MAKETHIN: unknown option {a.name!r} ignored", st.pos, MadxError)
        if opts["style"] not in STYLES:
            raise self.error(MadxError, f"MAKETHIN: style {opts['style']!r} is not one of "
                             f"{', '.join(STYLES)} (MAD-X stops)", st.pos)
        seq = self.sequences.get(name or "")
        if seq is None:
            self.warn(f"MAKETHIN: no sequence {name!r}: ignored (as MAD-X does)", st.pos,
                      MadxNameError)
            return
        if seq.refer not in ("centre", "center"):
            self.warn(f"MAKETHIN of {seq.name!r}: its REFER is {seq.refer.upper()}, MAD-X "
                      "slices only REFER=CENTRE sequences and ignores the command (madcrab "
                      "too): the sequence stays thick", st.pos, MadxUnsupportedError)
            return
        slicing = self._slicing()
        if opts["makeconsistent"]:
            self._consistent(slicing)
        _Slicer(self, seq, slicing, opts, st.pos).run()


class _Slicer:
    """The slicing of one sequence (MAD-X's SeqElList): new placements and element
    definitions, registered in the interpreter's element table as MAD-X does."""

    def __init__(self, ip, seq, slicing: dict, opts: dict, pos):
        self.ip, self.seq, self.slicing, self.pos = ip, seq, slicing, pos
        self.style = opts["style"]
        self.dipedge = opts["makedipedge"]
        self.end_markers = opts["makeendmarkers"]
        self.made: dict[tuple, ElemDef] = {}   # (id(thick), kind, i) -> new definition
        self.out: list = []                    # (definition, centre)
        self.warned: set = set()

    # -- helpers
    def num(self, v) -> float:
        v = self.ip.ev.eval(_expr(v)) if not isinstance(v, (int, float)) else v
        return float(v) if isinstance(v, (int, float)) else 0.0

    def new_def(self, key: tuple, name: str, base: str, attrs: dict, parent=None) -> ElemDef:
        d = self.made.get(key)
        if d is None:
            d = ElemDef(name, base, parent, attrs, self.pos)
            self.made[key] = d
            self.ip.elements[name] = d
        return d

    def copied(self, d: ElemDef, base: str, drop=()) -> dict:
        """The attributes of ``d`` a new element of class ``base`` takes
        (copy_params_from_elem: those MAD-X's class has, or madcrab's family reads)."""
        cls = element_class(base)
        keywords = element_keywords(base)
        return {k: v for k, v in d.attrs.items()
                if k not in DO_NOT_COPY and k not in drop
                and ((cls is None and keywords is None) or k == "l"
                     or (keywords is not None and k in keywords)
                     or (cls is not None and k in cls.parameters))}

    def place(self, d: ElemDef, centre: float) -> None:
        self.out.append((d, centre))

    # -- the sequence
    def run(self) -> None:
        seq = self.seq
        nodes = self.ip._expander().nodes(seq)
        if seq.boundary_markers:
            nodes = nodes[1:-1]
        for node in nodes:
            self.node(node)
        seq.placements = [Placement(d, c, None, self.pos, False, True) for d, c in self.out]
        seq.edited()
        self.ip.ev.invalidate()

    def node(self, node) -> None:
        d = node.target
        n, thick = self.ip.slices_of(d, self.slicing)
        base = d.base
        if abs(node.length) < _EPS or base == "matrix":
            self.place(d, node.centre)
        elif n == 0:
            self.place(d, node.centre)
        elif base == "drift":
            return
        elif base in TRANSLATED:
            self.translate(node, d, n, thick)
        elif n > 1:
            self.passive(node, d, n)
        else:
            self.end_marker(node, d, True)
            self.place(self.thin_copy(d, 1, 1), node.centre)
            self.end_marker(node, d, False)

    def end_marker(self, node, d: ElemDef, entry: bool) -> None:
        if not self.end_markers:
            return
        suffix = "_mken" if entry else "_mkex"
        m = self.new_def((id(d), suffix, 0), _plain(d.name) + suffix, "marker",
                         self.copied(d, "marker"))
        self.place(m, node.centre + (-0.5 if entry else 0.5) * node.length)

    def middle_marker(self, d: ElemDef) -> ElemDef:
        return self.new_def((id(d), "middle", 0), _plain(d.name), "marker",
                            self.copied(d, "marker"))

    def thin_copy(self, d: ElemDef, i: int, n: int) -> ElemDef:
        """A thin element of ``d``'s class (create_sliced_element): no length, ``lrad =
        l / n``, kicks divided by ``n``."""
        key = (id(d), "thin", i)
        if key in self.made:
            return self.made[key]
        attrs = self.copied(d, d.base)
        attrs["lrad"] = _value(_over(_expr(d.attrs.get("l", 0.0)), n), d.pos)
        if n > 1:
            for k in SLICED_ATTRIBUTES:
                if k in attrs:
                    attrs[k] = _value(_over(_expr(attrs[k]), n), d.pos)
        return self.new_def(key, thin_name(_plain(d.name), i, n), d.base, attrs, d.parent)

    def passive(self, node, d: ElemDef, n: int) -> None:
        """Any other class with ``n > 1`` slices: thin copies at COLLIM positions and a
        marker at the centre (slice_node_default)."""
        middle = n // 2 + 1
        for i in range(1, n + 1):
            if i == middle:
                self.place(self.middle_marker(d), node.centre)
            self.place(self.thin_copy(d, i, n),
                       node.centre + node.length * at_shift(n, i, "collim"))

    # -- magnets
    def as_sbend(self, d: ElemDef) -> ElemDef:
        """An RBEND as the SBEND MAD-X makes of it (sbend_from_rbend): arc length with
        RBARC, ``e1, e2 + angle/2``; named ``_name``."""
        key = (id(d), "sbend", 0)
        if key in self.made:
            return self.made[key]
        attrs = {k: v for k, v in d.attrs.items() if k not in ("slot_id", "assembly_id")}
        angle = _expr(d.attrs.get("angle", 0.0))
        length = _expr(d.attrs.get("l", 0.0))
        if self.ip.options.get("rbarc", True) and self.num(angle) != 0.0:
            arc = A.BinOp("/", length, A.Call("sinc", [_times(angle, 0.5)]))
            attrs["l"] = self.num(arc) if isinstance(length, float) and \
                isinstance(angle, float) else Deferred(arc, d.pos)
        for e in ("e1", "e2"):
            attrs[e] = _value(_plus(_expr(d.attrs.get(e, 0.0)), _times(angle, 0.5)), d.pos)
        return self.new_def(key, "_" + d.name, "sbend", attrs, d.parent)

    def translate(self, node, d: ElemDef, n: int, thick: bool) -> None:
        """QUADRUPOLE ... SOLENOID, ELSEPARATOR (slice_node_translate)."""
        base = d.base
        is_bend = base in ("sbend", "rbend")
        if base == "rbend":
            d = self.as_sbend(d)
        if thick and n > 1 and base not in ("quadrupole", "sbend", "rbend", "solenoid"):
            self.ip.warn(f"MAKETHIN: {d.name} nslices={n} thick slicing with nslices>1 for "
                         f"{base} not defined. Will use nslices=1 (as MAD-X)", self.pos,
                         MadxError)
            n = 1
        if n == 1 and thick and not is_bend:
            self.place(node.target, node.centre)
            return
        length = node.length
        c = node.centre
        entry = exit_ = None
        if is_bend and self.dipedge:
            entry, exit_ = self.dipedges(d)
            d = self.without_fringe(d)
        if entry is not None:
            self.place(entry, c - 0.5 * length)
        self.end_marker(node, d, True)
        if thick:
            self.thick_pieces(d, n, c, length, is_bend)
        else:
            middle = n // 2 + 1 if n > 1 else -1
            for i in range(1, n + 1):
                if i == middle:
                    self.place(self.middle_marker(d), c)
                if base == "solenoid":
                    s = self.thin_solenoid(d, i, n)
                elif base == "elseparator":
                    s = self.thin_separator(d, i, n)
                else:
                    s = self.thin_magnet(d, i, n)
                self.place(s, c + length * at_shift(n, i, self.style))
        self.end_marker(node, d, False)
        if exit_ is not None:
            self.place(exit_, c + 0.5 * length)

    def thin_magnet(self, d: ElemDef, i: int, n: int) -> ElemDef:
        """MULTIPOLE slice ``i`` of ``n`` (create_thin_slices)."""
        key = (id(d), "thin", i)
        if key in self.made:
            return self.made[key]
        at = d.attrs
        length = _expr(at.get("l", 0.0))
        kn = [_expr(at[k]) if k in at else None for k in ("k0", "k1", "k2", "k3")]
        ks = [_expr(at[k]) if k in at else None for k in ("k0s", "k1s", "k2s", "k3s")]
        with_length = True
        angle = None
        if "angle" in at:
            a = _expr(at["angle"])
            if kn[0] is not None:
                k0 = self.num(kn[0])
                if abs(k0 * self.num(length) - self.num(a)) > _EPS and abs(k0) > _EPS:
                    angle = _over(a, n)   # angle and k0 l differ: both kept
                if abs(k0) < _EPS:
                    kn[0], with_length = a, False
            else:
                kn[0], with_length = a, False
        attrs = self.copied(d, "multipole", drop=("angle", "kill_ent_fringe",
                                                  "kill_exi_fringe"))
        for name, ks_ in (("knl", kn), ("ksl", ks)):
            if all(k is None for k in ks_):
                continue
            items = []
            for j, k in enumerate(ks_):
                if k is None:
                    items.append(0.0)
                    continue
                if with_length or j > 0:
                    k = _times(k, length)
                items.append(_over(k, n))
            if not any(not isinstance(k, float) or abs(k) > _EPS for k in items):
                continue
            attrs[name] = items if all(isinstance(k, float) for k in items) else \
                Deferred(A.Array(items), d.pos)
        if angle is not None:
            attrs["angle"] = _value(angle, d.pos)
        attrs["lrad"] = _value(_over(length, n), d.pos)
        return self.new_def(key, thin_name(_plain(d.name), i, n), "multipole", attrs)

    def thin_solenoid(self, d: ElemDef, i: int, n: int) -> ElemDef:
        """Thin SOLENOID slice: ``ksi = ks l / n``, ``lrad = l / n``
        (create_thin_solenoid)."""
        key = (id(d), "thin", i)
        if key in self.made:
            return self.made[key]
        length = _expr(d.attrs.get("l", 0.0))
        attrs = self.copied(d, "solenoid", drop=("kill_ent_fringe", "kill_exi_fringe"))
        if "ks" in d.attrs:
            attrs["ksi"] = _value(_over(_times(_expr(d.attrs["ks"]), length), n), d.pos)
        attrs["lrad"] = _value(_over(length, n), d.pos)
        return self.new_def(key, thin_name(_plain(d.name), i, n), "solenoid", attrs, d.parent)

    def thin_separator(self, d: ElemDef, i: int, n: int) -> ElemDef:
        """Thin ELSEPARATOR slice: ``ex_l = ex l / n``, ``ey_l = ey l / n`` (given
        ``ex``, ``ey``), ``lrad = l / n``, the other attributes copied, ``ex``, ``ey``
        not (create_thin_elseparator)."""
        key = (id(d), "thin", i)
        if key in self.made:
            return self.made[key]
        length = _expr(d.attrs.get("l", 0.0))
        attrs = self.copied(d, "elseparator", drop=("ex", "ey"))
        for field in ("ex", "ey"):
            if field in d.attrs:
                attrs[field + "_l"] = _value(_over(_times(_expr(d.attrs[field]), length), n),
                                             d.pos)
        attrs["lrad"] = _value(_over(length, n), d.pos)
        return self.new_def(key, thin_name(_plain(d.name), i, n), "elseparator", attrs,
                            d.parent)

    def dipedges(self, d: ElemDef) -> tuple[ElemDef | None, ElemDef | None]:
        """The entry and exit DIPEDGEs of bend ``d`` (create_bend_dipedge_element)."""
        at = d.attrs
        h = _over_expr(_expr(at.get("angle", 0.0)), _expr(at.get("l", 0.0)))
        name = _plain(d.name)
        out = []
        for entry in (True, False):
            suffix = "_den" if entry else "_dex"
            if (id(d), suffix, 0) in self.made:   # made at an earlier node of d
                out.append(self.made[(id(d), suffix, 0)])
                continue
            if bool(self.ip._own(d, "kill_ent_fringe" if entry else "kill_exi_fringe",
                                 False)):
                out.append(None)
                continue
            attrs = {"h": _value(h, d.pos)}
            e = "e1" if entry else "e2"
            if e in at:
                attrs["e1"] = at[e]
            fint = "fint" if entry or "fintx" not in at else "fintx"
            if fint in at:
                attrs["fint"] = at[fint]
            for k in ("hgap", "tilt"):
                if k in at and (type(at[k]) is Deferred or self.num(at[k]) != 0.0):
                    attrs[k] = at[k]
            out.append(self.new_def((id(d), suffix, 0), name + suffix, "dipedge", attrs))
        return out[0], out[1]

    def without_fringe(self, d: ElemDef) -> ElemDef:
        """The bend without the fringe fields its dipedges carry
        (Remove_All_Fringe_Field_Parameters); MAD-X changes the element itself."""
        for k in FRINGE:
            d.attrs.pop(k, None)
        d.attrs["kill_ent_fringe"] = True
        d.attrs["kill_exi_fringe"] = True
        d.obj = None
        return d

    def thick_pieces(self, d: ElemDef, n: int, c: float, length: float,
                     is_bend: bool) -> None:
        """THICK=true: entry, body and exit pieces (create_thick_slice,
        place_thick_slice); one slice of a bend: a body piece ``name_bo`` of its whole
        length, without fringe fields (MAD-X 5.09, measured: its edges are lost without
        MAKEDIPEDGE)."""
        if n == 1:
            self.place(self.thick_piece(d, "_bo", 1.0, is_bend), c)
            return
        delta, big = thick_fractions(n, self.style == "teapot")
        for i in range(1, n + 1):
            kind = "_en" if i == 1 else ("_ex" if i == n else "_bo")
            if i == 1:
                rel = -0.5 + delta / 2
            elif i == n:
                rel = 0.5 - delta / 2
            else:
                rel = -0.5 + delta + (i - 1.5) * big
            self.place(self.thick_piece(d, kind, delta if kind != "_bo" else big, is_bend),
                       c + length * rel)

    def thick_piece(self, d: ElemDef, kind: str, fraction: float, is_bend: bool) -> ElemDef:
        key = (id(d), kind, 0)
        if key in self.made:
            return self.made[key]
        attrs = {k: v for k, v in d.attrs.items() if k not in DO_NOT_COPY}
        attrs["l"] = _value(_times(_expr(d.attrs.get("l", 0.0)), fraction), d.pos)
        if "angle" in d.attrs:
            attrs["angle"] = _value(_times(_expr(d.attrs["angle"]), fraction), d.pos)
        if is_bend:
            if kind == "_en":
                for k in ("e2", "h2"):
                    attrs.pop(k, None)
                attrs["fintx"] = 0.0
                attrs["kill_exi_fringe"] = True
            elif kind == "_ex":
                for k in ("e1", "h1"):
                    attrs.pop(k, None)
                attrs["kill_ent_fringe"] = True
                if "fintx" in attrs:
                    attrs.pop("fint", None)
                elif "fint" in attrs:
                    attrs["fintx"] = attrs.pop("fint")
            else:
                for k in FRINGE:
                    attrs.pop(k, None)
                attrs["kill_ent_fringe"] = True
                attrs["kill_exi_fringe"] = True
        return self.new_def(key, _plain(d.name) + kind, d.base, attrs)


def _plain(name: str) -> str:
    """A name without the ``_`` MAD-X puts before the SBEND it makes of an RBEND."""
    return name[1:] if name.startswith("_") else name


def _over_expr(a: object, b: object) -> object:
    """``a / b`` of numbers or expression trees (a zero ``b`` gives 0, MAD-X's h of a
    bend without length)."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return float(a) / float(b) if b else 0.0
    return A.BinOp("/", a, b)


__all__ = ["MakethinCommands", "at_shift", "thick_fractions", "thin_name"]
