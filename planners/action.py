"""The primitive-action protocol and the registry of implemented actions."""

from __future__ import annotations

from planners.context import ActionRecord, DressingContext


class ActionFailed(RuntimeError):
    """An action that could not do what it was asked (recorded, the run goes on)."""


class Action:
    """One primitive action of the queue (paper Table 1).

    The runner calls :meth:`start` once, then :meth:`update` every control step until it
    returns True. ``update`` commands actor poses for the end of the step through
    :meth:`planners.context.Actor.command`; actors it does not command hold still.

    Args:
        spec: the scenario's ``ActionSpec`` (type, parameters, index).
    """

    def __init__(self, spec) -> None:
        self.spec = spec
        self.record = ActionRecord(spec.index, spec.type, str(spec), start_time=0.0)

    def param(self, key: str, default=None):
        return self.spec.get(key, default)

    def start(self, ctx: DressingContext) -> None:  # pragma: no cover - trivial default
        """Plan what needs planning."""

    def update(self, ctx: DressingContext) -> bool:
        """Command this control step; True when the action has finished."""
        raise NotImplementedError

    def finish(self, ctx: DressingContext, status: str = "done", reason: str = "") -> bool:
        """Close the record; returns True so ``update`` can ``return self.finish(ctx)``."""
        self.record.end_time = ctx.time
        self.record.status = status
        self.record.reason = reason
        return True


def param_names(value) -> tuple[str, ...]:
    """An action parameter that may name one thing or several (an Align's effectors), as a
    tuple of names; ``None`` gives an empty one."""
    if value is None:
        return ()
    return (value,) if isinstance(value, str) else tuple(value)


def action_class(type_name: str) -> type[Action]:
    """The class implementing action ``type_name``.

    Raises:
        NotImplementedError: for an action type that this version cannot run yet.
    """
    from planners import grip, idle, release, track

    registry: dict[str, type[Action]] = {
        "grip": grip.Grip,
        "release": release.Release,
        "track": track.Track,
        "idle": idle.Idle,
    }
    for name in ("align", "drag", "stretch", "reach"):
        try:
            module = __import__(f"planners.{name}", fromlist=["ACTION"])
            registry[name] = module.ACTION
        except (ImportError, AttributeError):
            pass
    if type_name not in registry:
        raise NotImplementedError(
            f"action {type_name!r} is not implemented yet; implemented: {', '.join(sorted(registry))}"
        )
    return registry[type_name]
