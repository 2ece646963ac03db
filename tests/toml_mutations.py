"""Hypothesis strategies that mutate a valid user TOML file: drop, duplicate or retype keys,
put random values in, splice random text in; for the loaders' "only RigvalError" tests."""

import tomllib

import tomli_w
from hypothesis import strategies as st

SCALARS = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=3)),
    max_leaves=6)


def _paths(doc, prefix=()) -> list[tuple]:
    """Every key path of a TOML document (tables, arrays of tables, keys)."""
    out = []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc)
    for key, value in items:
        out.append((*prefix, key))
        if isinstance(value, dict) or (isinstance(value, list) and value
                                       and all(isinstance(v, dict) for v in value)):
            out += _paths(value, (*prefix, key))
    return out


def _parent(doc, path):
    for key in path[:-1]:
        doc = doc[key]
    return doc


@st.composite
def mutated_toml(draw, text: str) -> str:
    """`text` with one to three random mutations, as TOML text (maybe invalid TOML)."""
    doc = tomllib.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        kind = draw(st.sampled_from(["drop", "value", "add", "duplicate", "text"]))
        if kind == "text":  # random characters spliced into the file itself
            at = draw(st.integers(0, len(text)))
            return text[:at] + draw(st.text(max_size=20)) + text[at:]
        if kind == "duplicate":  # a line repeated: a duplicate key, or two equal tables
            lines = text.splitlines()
            i = draw(st.integers(0, len(lines) - 1))
            return "\n".join(lines[:i + 1] + [lines[i]] + lines[i + 1:])
        if not paths:
            continue
        path = draw(st.sampled_from(paths))
        parent = _parent(doc, path)
        if kind == "drop":
            del parent[path[-1]]
        elif kind == "value":
            parent[path[-1]] = draw(VALUES)
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(VALUES)
    return tomli_w.dumps(doc)
