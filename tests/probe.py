"""White-box access to the engine for tests: chiralgran._inspect.EngineView (read-only
copies; changes go through get_state/set_state)."""
from chiralgran._inspect import EngineView, view

__all__ = ["EngineView", "view"]
