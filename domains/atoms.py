"""Ground atoms, symbolic states, and the typed vocabulary a domain declares.

An atom is a predicate applied to object names; a state is the set of atoms that hold (closed-world:
anything absent is false). The vocabulary (types, predicates, objects) is what goal strings and demo
files are checked against, so a typo is refused with the list of what is known instead of silently
producing an unreachable goal.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

State = frozenset  # frozenset[Atom]


@dataclass(frozen=True, order=True)
class Atom:
    predicate: str
    args: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.predicate}({', '.join(self.args)})"


class VocabularyError(ValueError):
    """A goal or demo names a predicate, object or type the domain does not have."""


@dataclass(frozen=True)
class Vocabulary:
    """Types (with parents), predicate signatures (parameter types) and typed objects of a domain."""

    type_parents: dict[str, str | None]
    predicates: dict[str, tuple[str, ...]]
    objects: dict[str, str]  # name -> most specific type

    def is_a(self, kind: str, ancestor: str) -> bool:
        while kind is not None:
            if kind == ancestor:
                return True
            kind = self.type_parents.get(kind)
        return False

    def check(self, atom: Atom) -> Atom:
        if atom.predicate not in self.predicates:
            raise VocabularyError(
                f"unknown predicate {atom.predicate!r} in {atom}; known predicates: "
                + ", ".join(f"{p}({', '.join(t)})" for p, t in self.predicates.items())
            )
        sig = self.predicates[atom.predicate]
        if len(sig) != len(atom.args):
            raise VocabularyError(f"{atom} has {len(atom.args)} argument(s); {atom.predicate} takes ({', '.join(sig)})")
        for arg, kind in zip(atom.args, sig, strict=True):
            if arg not in self.objects:
                raise VocabularyError(f"unknown object {arg!r} in {atom}; known objects: {', '.join(self.objects)}")
            if not self.is_a(self.objects[arg], kind):
                fits = [o for o, t in self.objects.items() if self.is_a(t, kind)]
                raise VocabularyError(
                    f"{arg} is a {self.objects[arg]}, but {atom.predicate} needs a {kind} there; "
                    f"valid: {', '.join(fits)}"
                )
        return atom

    def parse(self, text: str) -> Atom:
        return self.check(parse_atom(text))


_ATOM = re.compile(r"^\s*([A-Za-z_][\w-]*)\s*\(\s*([^()]*?)\s*\)\s*$")


def parse_atom(text: str) -> Atom:
    """`is_button_in_slot(red_button, board3_slot2)` -> Atom; malformed text raises VocabularyError."""
    m = _ATOM.match(text)
    if not m:
        raise VocabularyError(
            f"malformed goal {text!r}; expected predicate(arg, ...), e.g. is_button_in_slot(red_button, board3_slot2)"
        )
    args = tuple(a.strip() for a in m.group(2).split(",")) if m.group(2).strip() else ()
    if any(not re.fullmatch(r"\??[A-Za-z_][\w-]*", a) for a in args):  # ?x: a lifted variable
        raise VocabularyError(f"malformed argument list in {text!r}; arguments are object names separated by commas")
    return Atom(m.group(1), args)


def format_state(state) -> list[str]:
    return sorted(str(a) for a in state)
