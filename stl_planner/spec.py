"""STL formulas over box regions: syntax tree, parser and the planner's fragment.

Two layers:

* The *syntax tree* (`Atom`, `And`, `Or`, `Eventually`, `Always`) is plain STL in positive
  normal form. Exact robustness (`stl_planner.robustness`) evaluates any tree built from it.
* The *fragment* (`normalize`) is what the spline encodings of chapters 3-4 handle
  (thesis Definition 2.1.1): a boolean combination of `F[a,b] s`, `G[a,b] s`,
  `F[a,b] G[0,tau] s` and `G[a,b] F[0,tau] s`, where `s` is a *state formula* (atoms, negated
  atoms, `&`, `|`, no time).

Grammar of the text form (temporal operators bind tighter than `&`, which binds tighter than `|`,
which binds tighter than `->`):

    formula := disj ('->' formula)?
    disj    := conj ('|' conj)*
    conj    := until ('&' until)*
    until   := unary ('U' '[' NUM ',' NUM ']' unary)?
    unary   := '!' unary | ('F' | 'G') '[' NUM ',' NUM ']' unary | '(' formula ')' | NAME

`a -> b` is `!a | b`, and '!' of any formula without `U` is pushed down to its atoms (`!F[a,b]
x = G[a,b] !x`, `!(x & y) = !x | !y`): the tree is always in positive normal form.

`F`, `G` and `U` are operators only when followed by `[`, so regions may be called `F`, `G`
or `U` (the two-target benchmark's goal is `G`). `a U[..] b U[..] c` must be parenthesised.

Input size is bounded (`SpecError` with the position where a limit is crossed): at most
`MAX_NESTING` (100) levels of parentheses and `F`/`G` operators, at most `MAX_ATOMS` (1000) atom
occurrences; every function on the tree recurses no deeper than the nesting.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import ClassVar, Iterator, Union


class SpecError(ValueError):
    """A formula that does not parse or is outside the supported fragment.

    `position` is the 0-based character offset in the formula text (None if unknown).
    """

    def __init__(self, message: str, position: int | None = None, text: str | None = None):
        self.message = message
        self.position = position
        self.text = text
        super().__init__(self.__str__())

    def __str__(self) -> str:
        if self.position is None:
            return self.message
        out = f"{self.message} (at character {self.position})"
        if self.text is not None:
            out += f"\n    {self.text}\n    {' ' * self.position}^"
        return out


# --------------------------------------------------------------------------- syntax tree
#
# Each node type knows its own structure: its atoms, its time bound (Definition 2.1.2), its
# temporal depth, and how to combine its children's values under a `Semantics` (an algebra with
# one method per operator). The exact monitor (robustness.py), the smooth encodings of state
# formulas (encoding.py) and the first stage's target boxes (initial_guess.py) are semantics;
# the recursion over the tree lives here, once.


class Semantics:
    """Values of formulas, operator by operator; `Formula.evaluate` does the recursion. A
    semantics for state formulas only (no time) leaves the temporal methods unimplemented."""

    def atom(self, atom: "Atom"):
        raise NotImplementedError

    def conjunction(self, values: list):
        raise NotImplementedError

    def disjunction(self, values: list):
        raise NotImplementedError

    def eventually(self, a: float, b: float, value):
        raise NotImplementedError(f"{type(self).__name__} has no time operators")

    def always(self, a: float, b: float, value):
        raise NotImplementedError(f"{type(self).__name__} has no time operators")

    def until(self, a: float, b: float, left, right):
        raise NotImplementedError(f"{type(self).__name__} has no time operators")


@dataclass(frozen=True)
class Atom:
    """'position inside box `region`', or its negation. `pos` is where it appears in the text."""
    region: str
    negated: bool = False
    pos: int | None = None

    def __str__(self) -> str:
        return ("!" if self.negated else "") + self.region

    def atoms(self) -> Iterator["Atom"]:
        yield self

    def time_bound(self) -> float:
        return 0.0

    def depth(self) -> int:
        return 0

    def evaluate(self, semantics: Semantics):
        return semantics.atom(self)

    def negation(self) -> "Atom":
        """not self, in positive normal form (every node type has one: '!' of a formula is
        pushed down to its atoms; robustness(!phi) = -robustness(phi), and min/max and F/G
        are each other's duals, so the rewrite is exact)."""
        return Atom(self.region, not self.negated, self.pos)


@dataclass(frozen=True)
class _Junction:
    children: tuple
    pos: int | None = None
    symbol = ""

    def __str__(self) -> str:
        return "(" + f" {self.symbol} ".join(map(str, self.children)) + ")"

    def atoms(self) -> Iterator[Atom]:
        for child in self.children:
            yield from child.atoms()

    def time_bound(self) -> float:
        return max(child.time_bound() for child in self.children)

    def depth(self) -> int:
        return max(child.depth() for child in self.children)


@dataclass(frozen=True)
class And(_Junction):
    symbol = "&"

    def evaluate(self, semantics: Semantics):
        return semantics.conjunction([child.evaluate(semantics) for child in self.children])

    def negation(self) -> "Formula":
        return joined(Or, [child.negation() for child in self.children], self.pos)


@dataclass(frozen=True)
class Or(_Junction):
    symbol = "|"

    def evaluate(self, semantics: Semantics):
        return semantics.disjunction([child.evaluate(semantics) for child in self.children])

    def negation(self) -> "Formula":
        return joined(And, [child.negation() for child in self.children], self.pos)


def joined(kind, parts: list, pos: int | None = None) -> "Formula":
    """kind (And or Or) of parts, a part of the same kind spliced in: the parser's flat form."""
    flat = []
    for part in parts:
        flat.extend(part.children if isinstance(part, kind) else (part,))
    return flat[0] if len(flat) == 1 else kind(tuple(flat), pos)


@dataclass(frozen=True)
class _Temporal:
    a: float
    b: float
    child: "Formula"
    pos: int | None = None
    symbol = ""

    def __str__(self) -> str:
        return f"{self.symbol}[{_num(self.a)},{_num(self.b)}] {self.child}"

    def atoms(self) -> Iterator[Atom]:
        yield from self.child.atoms()

    def time_bound(self) -> float:
        return self.b + self.child.time_bound()

    def depth(self) -> int:
        return 1 + self.child.depth()


@dataclass(frozen=True)
class Eventually(_Temporal):
    symbol = "F"

    def evaluate(self, semantics: Semantics):
        return semantics.eventually(self.a, self.b, self.child.evaluate(semantics))

    def negation(self) -> "Always":
        return Always(self.a, self.b, self.child.negation(), self.pos)


@dataclass(frozen=True)
class Always(_Temporal):
    symbol = "G"

    def evaluate(self, semantics: Semantics):
        return semantics.always(self.a, self.b, self.child.evaluate(semantics))

    def negation(self) -> Eventually:
        return Eventually(self.a, self.b, self.child.negation(), self.pos)


@dataclass(frozen=True)
class Until:
    """left U[a,b] right: right holds at some t' in [t+a, t+b], and left holds on all of [t, t']
    (both ends included, as in Maler-Nickovic / Donze's robust semantics)."""
    a: float
    b: float
    left: "Formula"
    right: "Formula"
    pos: int | None = None

    def __str__(self) -> str:
        return f"({self.left} U[{_num(self.a)},{_num(self.b)}] {self.right})"

    def atoms(self) -> Iterator[Atom]:
        yield from self.left.atoms()
        yield from self.right.atoms()

    def time_bound(self) -> float:
        return self.b + max(self.left.time_bound(), self.right.time_bound())

    def depth(self) -> int:
        return 1 + max(self.left.depth(), self.right.depth())

    def evaluate(self, semantics: Semantics):
        return semantics.until(self.a, self.b, self.left.evaluate(semantics), self.right.evaluate(semantics))

    def negation(self):
        # (its dual is a release, which neither the language nor the planner has)
        raise SpecError("'!' of a 'U' is not supported: its negation is a release, which the "
                        "language does not have", self.pos)


Formula = Union[Atom, And, Or, Eventually, Always, Until]


def _num(x: float) -> str:
    return f"{x:g}"


def atoms(phi: Formula) -> Iterator[Atom]:
    """Every atom occurrence in a formula, left to right."""
    return phi.atoms()


def time_bound(phi: Formula) -> float:
    """Definition 2.1.2: the largest sum of nested upper bounds."""
    return phi.time_bound()


def temporal_depth(phi: Formula) -> int:
    return phi.depth()


# --------------------------------------------------------------------------- parser

MAX_NESTING = 100   # parentheses, '!' and F/G operators inside one another
MAX_ATOMS = 1000    # atom occurrences in one formula
NAME_PATTERN = r"[A-Za-z_][A-Za-z0-9_]*"   # a region name the tokenizer reads as one name

_TOKEN = re.compile(
    r"\s*(?:(?P<num>[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>" + NAME_PATTERN + r")"
    r"|(?P<op>->|[!&|()\[\],]))")


def _tokenize(text: str) -> list[tuple[str, str, int]]:
    tokens, i = [], 0
    while i < len(text):
        if text[i].isspace():
            i += 1
            continue
        m = _TOKEN.match(text, i)
        if not m or m.end() == i:
            raise SpecError(f"unexpected character {text[i]!r}", i, text)
        kind = m.lastgroup
        start = m.start(kind)
        tokens.append((kind, m.group(kind), start))
        i = m.end()
    tokens.append(("end", "", len(text)))
    return tokens


class _Parser:
    def __init__(self, text: str):
        self.text = text
        self.tokens = _tokenize(text)
        self.i = 0
        self.depth = 0      # parentheses, '!' and F/G operators open around the current token
        self.n_atoms = 0

    def peek(self, k: int = 0):
        return self.tokens[min(self.i + k, len(self.tokens) - 1)]

    def take(self):
        tok = self.tokens[self.i]
        self.i += 1
        return tok

    def error(self, message: str, pos: int | None = None) -> SpecError:
        return SpecError(message, self.peek()[2] if pos is None else pos, self.text)

    def expect(self, value: str):
        kind, val, pos = self.peek()
        if val != value or kind == "name":
            found = "end of formula" if kind == "end" else repr(val)
            raise self.error(f"expected {value!r}, found {found}")
        return self.take()

    def parse(self) -> Formula:
        if self.peek()[0] == "end":
            raise self.error("empty formula")
        phi = self.implication()
        kind, val, pos = self.peek()
        if kind != "end":
            if val == ")":
                raise self.error("unbalanced parenthesis: ')' without a matching '('")
            raise self.error(f"unexpected {val!r}; expected '&', '|', '->' or end of formula")
        return phi

    def implication(self) -> Formula:
        """premise -> conclusion, that is !premise | conclusion (right-associative), read in a
        loop: a chain of arrows is no deeper than its parts."""
        parts = [(self.peek()[2], self.disjunction())]
        while self.peek()[1] == "->":
            self.take()
            parts.append((self.peek()[2], self.disjunction()))
        phi = parts[-1][1]
        for pos, premise in reversed(parts[:-1]):
            phi = joined(Or, [self.negation_of(premise, pos), phi], pos)
        return phi

    def negation_of(self, phi: Formula, pos: int) -> Formula:
        try:
            return phi.negation()
        except SpecError as err:       # (a 'U' inside it: the error at the '!' or '->')
            raise SpecError(err.message, pos, self.text) from None

    def disjunction(self) -> Formula:
        pos = self.peek()[2]
        items = [self.conjunction()]
        while self.peek()[1] == "|":
            self.take()
            items.append(self.conjunction())
        return items[0] if len(items) == 1 else Or(tuple(items), pos)

    def conjunction(self) -> Formula:
        pos = self.peek()[2]
        items = [self.until()]
        while self.peek()[1] == "&":
            self.take()
            items.append(self.until())
        return items[0] if len(items) == 1 else And(tuple(items), pos)

    def until(self) -> Formula:
        pos = self.peek()[2]
        left = self.unary()
        if not self._is_operator("U"):
            return left
        self.take()
        a, b = self.interval()
        right = self.unary()
        if self._is_operator("U"):
            raise self.error("chained 'U': parenthesise, e.g. (a U[0,5] b) U[0,5] c")
        return Until(a, b, left, right, pos)

    def atom(self, name: str, negated: bool, pos: int) -> Atom:
        self.n_atoms += 1
        if self.n_atoms > MAX_ATOMS:
            raise SpecError(f"formula too large: more than {MAX_ATOMS} atoms", pos, self.text)
        return Atom(name, negated, pos)

    def enter(self, pos: int):
        """One level deeper (a '(', '!' or an F/G operator), refused beyond MAX_NESTING: the parser
        and every function on the tree recurse once per level (Python's recursion limit)."""
        if self.depth >= MAX_NESTING:
            raise SpecError(f"spec nesting deeper than {MAX_NESTING} (parentheses, '!' and F/G operators)",
                            pos, self.text)
        self.depth += 1

    def unary(self) -> Formula:
        kind, val, pos = self.peek()
        if val == "!" and kind == "op":
            self.enter(pos)
            self.take()
            phi = self.negation_of(self.unary(), pos)
            self.depth -= 1
            return phi
        if val == "(" and kind == "op":
            self.enter(pos)
            self.take()
            phi = self.implication()
            if self.peek()[1] != ")":
                raise SpecError("unbalanced parenthesis: '(' is never closed", pos, self.text)
            self.take()
            self.depth -= 1
            return phi
        if kind == "name" and self._is_temporal():
            self.enter(pos)
            self.take()
            a, b = self.interval()
            child = self.unary()
            self.depth -= 1
            return (Eventually if val == "F" else Always)(a, b, child, pos)
        if kind == "name":
            self.take()
            return self.atom(val, False, pos)
        if kind == "end":
            raise self.error("formula ends where a region, '!', '(' , 'F[' or 'G[' was expected")
        raise self.error(f"unexpected {val!r}; expected a region, '!', '(', 'F[' or 'G['")

    def _is_temporal(self) -> bool:
        return self._is_operator("F") or self._is_operator("G")

    def _is_operator(self, name: str) -> bool:
        kind, val, _ = self.peek()
        return kind == "name" and val == name and self.peek(1)[1] == "["

    def interval(self) -> tuple[float, float]:
        open_pos = self.expect("[")[2]
        a = self.number()
        self.expect(",")
        b = self.number()
        self.expect("]")
        if a < 0:
            raise SpecError(f"interval [{_num(a)},{_num(b)}] starts before 0", open_pos, self.text)
        if b < a:
            raise SpecError(f"reversed interval [{_num(a)},{_num(b)}]: the end must not come before "
                            "the start", open_pos, self.text)
        return a, b

    def number(self) -> float:
        kind, val, pos = self.peek()
        if kind != "num":
            found = "end of formula" if kind == "end" else repr(val)
            raise self.error(f"expected a number, found {found}")
        self.take()
        x = float(val)
        if not math.isfinite(x):
            raise SpecError(f"interval bound {val} is not finite", pos, self.text)
        return x


def parse(text: str) -> Formula:
    """Parse the text form of a formula; raise `SpecError` with the character position."""
    if not isinstance(text, str):
        raise SpecError(f"the formula must be a string, got {type(text).__name__}")
    return _Parser(text).parse()


# --------------------------------------------------------------------------- fragment

@dataclass(frozen=True)
class TemporalTask:
    """One temporal operator of the fragment, over a state formula `state`: one subclass per
    kind, each knowing its formula, how the planner encodes it (`encode`, which calls the one
    method of the planner's encoding for that kind) and what the first stage must do for it
    (`visit`)."""
    a: float
    b: float
    state: Formula
    tau: float = 0.0
    pos: int | None = None
    hold: Formula | None = None
    kind: ClassVar[str] = ""
    has_start_variable: ClassVar[bool] = False   # a variable start time t' in [a, b] (4.14)

    def to_formula(self) -> Formula:
        raise NotImplementedError

    def encode(self, encoding):
        """The smooth robustness of this task: `encoding` has one method per kind."""
        raise NotImplementedError

    def visit(self) -> tuple[float, float, float]:
        """(earliest arrival, latest arrival, dwell) in the state's region for the first stage;
        a negative dwell -tau/2 means repeated visits at most tau apart."""
        raise NotImplementedError

    def operands(self, op: str) -> tuple:
        """Its operands under `op` ('&': conjuncts, '|': alternatives): a task is its own."""
        return (self,)

    def __str__(self) -> str:
        return str(self.to_formula())


@dataclass(frozen=True)
class ReachTask(TemporalTask):
    """F[a,b] s"""
    kind: ClassVar[str] = "F"

    def to_formula(self) -> Formula:
        return Eventually(self.a, self.b, self.state, self.pos)

    def encode(self, encoding):
        return encoding.eventually(self)

    def visit(self):
        return self.a, self.b, 0.0


@dataclass(frozen=True)
class HoldTask(TemporalTask):
    """G[a,b] s"""
    kind: ClassVar[str] = "G"

    def to_formula(self) -> Formula:
        return Always(self.a, self.b, self.state, self.pos)

    def encode(self, encoding):
        return encoding.always(self)

    def visit(self):
        return self.a, self.a, self.b - self.a


@dataclass(frozen=True)
class ReachHoldTask(TemporalTask):
    """F[a,b] G[0,tau] s"""
    kind: ClassVar[str] = "FG"
    has_start_variable: ClassVar[bool] = True

    def to_formula(self) -> Formula:
        return Eventually(self.a, self.b, Always(0.0, self.tau, self.state), self.pos)

    def encode(self, encoding):
        return encoding.reach_hold(self)

    def visit(self):
        return self.a, self.b, self.tau


# More revisits than this and a recurrence G[a,b] F[0,tau] s is planned as the hold G[a+tau,b] s
# that implies it (any t in [a,b] has t' = min(t + tau, b) in [t, t+tau]): a spline of at most
# 40 points cannot make them, and the relaxation's windows (4 per tau) and the first stage's
# revisits grow without bound as tau shrinks (G[10,12] F[0,0.001] s: 8,000 windows, minutes to
# build). The exact monitor still judges the formula.
DENSE_RECURRENCE_REVISITS = 16


@dataclass(frozen=True)
class RecurTask(TemporalTask):
    """G[a,b] F[0,tau] s"""
    kind: ClassVar[str] = "GF"

    def to_formula(self) -> Formula:
        return Always(self.a, self.b, Eventually(0.0, self.tau, self.state), self.pos)

    @property
    def dense(self) -> bool:
        return self.b - self.a > DENSE_RECURRENCE_REVISITS * self.tau

    def implied_hold(self) -> HoldTask:
        return HoldTask(self.a + self.tau, self.b, self.state, pos=self.pos)

    def encode(self, encoding):
        return encoding.always(self.implied_hold()) if self.dense else encoding.recur(self)

    def visit(self):
        return self.implied_hold().visit() if self.dense else (self.a, self.b + self.tau, -self.tau / 2)


@dataclass(frozen=True)
class UntilTask(TemporalTask):
    """hold U[a,b] s"""
    kind: ClassVar[str] = "U"

    def to_formula(self) -> Formula:
        return Until(self.a, self.b, self.hold, self.state, self.pos)

    def encode(self, encoding):
        return encoding.until(self)

    def visit(self):
        return self.a, self.b, 0.0


@dataclass(frozen=True)
class Junction:
    """A boolean combination of fragment nodes: op is '&' or '|'."""
    op: str
    children: tuple

    def to_formula(self) -> Formula:
        kids = tuple(c.to_formula() for c in self.children)
        return And(kids) if self.op == "&" else Or(kids)

    def encode(self, encoding):
        kids = [c.encode(encoding) for c in self.children]
        return encoding.conjunction(kids) if self.op == "&" else encoding.disjunction(kids)

    def operands(self, op: str) -> tuple:
        """Its operands under `op` ('&': conjuncts, '|': alternatives): its children if it is
        that junction, else itself."""
        return self.children if self.op == op else (self,)

    def __str__(self) -> str:
        return str(self.to_formula())


Fragment = Union[TemporalTask, Junction]


def is_state(phi: Formula) -> bool:
    return temporal_depth(phi) == 0


def is_avoidance(task: Fragment) -> bool:
    """An 'always-safe' conjunct: G over negated atoms only (the thesis keeps these as constraints)."""
    return (isinstance(task, HoldTask)
            and all(at.negated for at in atoms(task.state))
            and not _has_or(task.state))


def _has_or(phi: Formula) -> bool:
    if isinstance(phi, Or):
        return True
    if isinstance(phi, And):
        return any(_has_or(c) for c in phi.children)
    return False


def normalize(phi: Formula, text: str | None = None) -> Fragment:
    """Rewrite a syntax tree into the encodable fragment, or raise `SpecError` where it cannot be.

    Rewrites that keep the semantics exactly: `F(x | y) = F x | F y`, `G(x & y) = G x & G y`,
    `F[a,b] G[c,d] s = F[a+c,b+c] G[0,d-c] s` (and the same for `G F`), and a bare state formula
    at top level (a condition at t = 0) becomes `F[0,0] s`.
    """
    if isinstance(phi, (And, Or)):
        op = "&" if isinstance(phi, And) else "|"
        kids = []
        for c in phi.children:
            n = normalize(c, text)
            # flatten same-operator junctions so the smooth min/max sees all arguments at once
            kids.extend(n.children if isinstance(n, Junction) and n.op == op else [n])
        return kids[0] if len(kids) == 1 else Junction(op, tuple(kids))
    if isinstance(phi, Atom):
        return ReachTask(0.0, 0.0, phi, pos=phi.pos)
    if isinstance(phi, Until):
        for side in (phi.left, phi.right):
            if not is_state(side):
                where = _first_temporal_pos(side)
                raise SpecError("unsupported until: both sides of 'U' must be without time "
                                "operators (regions, '!', '&', '|')",
                                where if where is not None else phi.pos, text)
        return UntilTask(phi.a, phi.b, phi.right, pos=phi.pos, hold=phi.left)
    # temporal operator
    kind = "F" if isinstance(phi, Eventually) else "G"
    child = phi.child
    if is_state(child):
        return (ReachTask if kind == "F" else HoldTask)(phi.a, phi.b, child, pos=phi.pos)
    # distribute over the matching junction
    if kind == "F" and isinstance(child, Or):
        return normalize(Or(tuple(Eventually(phi.a, phi.b, c, phi.pos) for c in child.children),
                            child.pos), text)
    if kind == "G" and isinstance(child, And):
        return normalize(And(tuple(Always(phi.a, phi.b, c, phi.pos) for c in child.children),
                             child.pos), text)
    if isinstance(child, (Eventually, Always)) and is_state(child.child):
        inner = "F" if isinstance(child, Eventually) else "G"
        if inner == kind or child.b == child.a:
            # F[a,b] F[c,d] s = F[a+c, b+d] s ; G[a,b] G[c,d] s = G[a+c, b+d] s; and F[c,c] s =
            # G[c,c] s is s shifted by c (as a recurrence its windows would have zero width)
            return (ReachTask if kind == "F" else HoldTask)(phi.a + child.a, phi.b + child.b,
                                                            child.child, pos=phi.pos)
        return (ReachHoldTask if kind == "F" else RecurTask)(phi.a + child.a, phi.b + child.a, child.child,
                                                             tau=child.b - child.a, pos=phi.pos)
    if isinstance(child, Until) or (isinstance(child, (Eventually, Always)) and not is_state(child.child)):
        where = child.pos if child.pos is not None else phi.pos
        what = "'U' under 'F'/'G'" if isinstance(child, Until) else "three nested time operators"
        raise SpecError(f"unsupported nesting ({what}): only F[a,b] G[c,d] s and G[a,b] F[c,d] s "
                        "(s without time operators) can be nested, and 'U' only at the top "
                        "level of the formula's boolean structure", where, text)
    where = child.pos if child.pos is not None else phi.pos
    raise SpecError(
        "unsupported nesting: only F[a,b] G[c,d] s and G[a,b] F[c,d] s (s without time operators) "
        "can be nested, and F may only be pushed through '|', G only through '&'", where, text)


def _first_temporal_pos(phi: Formula) -> int | None:
    if isinstance(phi, (Eventually, Always, Until)):
        return phi.pos
    if isinstance(phi, (And, Or)):
        for c in phi.children:
            pos = _first_temporal_pos(c)
            if pos is not None:
                return pos
    return None


def fragment_tasks(frag: Fragment) -> Iterator[TemporalTask]:
    if isinstance(frag, TemporalTask):
        yield frag
    else:
        for c in frag.children:
            yield from fragment_tasks(c)


def split_avoidance(frag: Fragment) -> tuple[Fragment | None, list[TemporalTask]]:
    """Split top-level 'always avoid' conjuncts off a fragment: (the rest, the avoidance tasks).

    Only a top-level conjunction is split: under a disjunction safety is not mandatory.
    """
    parts = frag.operands("&")
    safe = [c for c in parts if is_avoidance(c)]
    rest = [c for c in parts if not is_avoidance(c)]
    if not rest:
        return None, safe
    if len(rest) == len(parts):
        return frag, []
    return (rest[0] if len(rest) == 1 else Junction("&", tuple(rest))), safe
