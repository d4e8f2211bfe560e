"""Structural mutations of JSON documents, for the fuzz tests of the readers and the command line."""

import copy


def tree_paths(doc, prefix=()):
    """Every path (a tuple of keys and indices) to a value inside ``doc``."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield prefix + (k,)
            yield from tree_paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield prefix + (i,)
            yield from tree_paths(v, prefix + (i,))


def apply_edits(doc, edits):
    """``doc`` with each ``(path, delete, junk)`` edit made in turn: the value
    at ``path`` deleted or replaced by a copy of ``junk`` (an edit whose path
    an earlier one removed is skipped)."""
    for path, delete, junk in edits:
        target = doc
        try:
            for key in path[:-1]:
                target = target[key]
            if delete:
                del target[path[-1]]
            else:
                target[path[-1]] = copy.deepcopy(junk)  # st.just gives one object to every draw
        except (KeyError, IndexError, TypeError):
            pass
    return doc
