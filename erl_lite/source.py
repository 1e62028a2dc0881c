"""show_source: the book prints the library's own code beside its pseudocode."""

from __future__ import annotations

import inspect
import textwrap


def source_text(*objects) -> str:
    """The source code of ``objects`` (functions, methods, classes, properties), one
    after another."""
    if not objects:
        raise ValueError(
            "show_source needs at least one function, method, class or property"
        )
    parts = []
    for obj in objects:
        target = obj.fget if isinstance(obj, property) else obj
        try:
            parts.append(textwrap.dedent(inspect.getsource(target)).rstrip())
        except (TypeError, OSError):
            raise ValueError(
                f"show_source: no Python source for {obj!r} (a function, method, class "
                "or property of erl_lite?)"
            ) from None
    return "\n\n".join(parts)


def show_source(*objects):
    """The source of ``objects`` as a Python listing for a notebook (an IPython Markdown
    object).

    ``erl.show_source(erl.SepCEM.ask, erl.SepCEM.tell)`` in a notebook cell shows both
    methods, highlighted, as the book prints them; ``source_text`` gives the plain
    string.
    """
    from IPython.display import Markdown

    return Markdown("```python\n" + source_text(*objects) + "\n```")
