"""View selection, shared by the adapters and the loader: a preset, one view name, or a list."""
from __future__ import annotations

from collections.abc import Sequence

from benchmark.constants import ROOT_VIEW, VIEWS
from benchmark.errors import BenchmarkError, unknown_name

VIEW_PRESETS: dict[str, tuple[str, ...]] = {"all": VIEWS, "root": (ROOT_VIEW,)}


def resolve_views(views: str | Sequence[str]) -> tuple[str, ...]:
    """``"all"``, ``"root"``, one view name or a list of them -> view names, in the order given."""
    names = VIEW_PRESETS.get(views, (views,)) if isinstance(views, str) else tuple(views)
    for view in names:
        if view in VIEW_PRESETS and not isinstance(views, str):
            raise BenchmarkError(f"views {list(names)!r}: {view!r} is a preset, which stands alone "
                                 f"(views={view}), not in a list of view names ({', '.join(VIEWS)})")
        if view not in VIEWS:
            raise unknown_name("view", view, [*VIEWS, *VIEW_PRESETS] if isinstance(views, str) else VIEWS)
    if not names or len(set(names)) != len(names):
        raise BenchmarkError(f"views {list(names)!r} must be a non-empty list without repeats of "
                             f"{', '.join(VIEWS)}, or one of {', '.join(VIEW_PRESETS)}")
    return names


def canonical_views(views: str | Sequence[str]) -> tuple[str, ...]:
    """``resolve_views`` in dataset order: how adapters hold their views and emit their maps."""
    chosen = resolve_views(views)
    return tuple(v for v in VIEWS if v in chosen)
