"""Name -> thing tables that plugins fill, remembering which plugin added each name.

An entry may be lazy: registered as a "module:attribute" target with its one-line doc,
and imported on first `registry[name]`. Plugins register their simulators and perception
pipelines this way, so that commands that only read trees (`trrg-validate`, `trrg-nodes`,
`trrg-tree`) never import them.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable, Iterator
from typing import Any, Generic, TypeVar

T = TypeVar("T")
_PLAIN_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TARGET = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
_EXPERIMENT_NAME = re.compile(r"^[a-z][a-z0-9]*(-[a-z0-9]+)*$")
_UNLOADED = object()


class DuplicateNameError(Exception):
    """Two plugins registered the same name."""


class PluginError(Exception):
    """An installed plugin could not be loaded or registered something invalid."""


class Entry(Generic[T]):
    """One registered name: the thing itself, or a "module:attribute" target imported on
    first use of `item`."""

    def __init__(
        self,
        name: str,
        plugin: str,
        target: str | None = None,
        doc: str | None = None,
        item: Any = _UNLOADED,
    ):
        self.name = name
        self.plugin = plugin
        self.target = target
        self._doc = doc
        self._item = item

    @property
    def loaded(self) -> bool:
        return self._item is not _UNLOADED

    @property
    def item(self) -> T:
        if self._item is _UNLOADED:
            self._item = self._load()
        return self._item

    @property
    def doc(self) -> str:
        """The first line of what it is; a lazy entry's is given at registration."""
        text = self._doc if self._doc is not None else getattr(self._item, "doc", "")
        return (text or "").strip().split("\n")[0]

    def _load(self) -> Any:
        module_name, _, attribute = (self.target or "").partition(":")
        try:
            found: Any = importlib.import_module(module_name)
            for part in attribute.split("."):
                found = getattr(found, part)
        except (Exception, SystemExit) as error:  # a module's sys.exit() on import too
            raise PluginError(
                f"plugin '{self.plugin}': '{self.name}' ({self.target}) cannot be loaded:"
                f" {type(error).__name__}: {error}"
            ) from error
        return found

    def __repr__(self) -> str:
        what = repr(self._item) if self.loaded else f"lazy {self.target}"
        return f"Entry({self.name!r}, {what}, plugin={self.plugin!r})"


class Registry(Generic[T]):
    """One kind of plugin contribution (node types, backends, ...)."""

    def __init__(self, kind: str):
        self.kind = kind
        self._entries: dict[str, Entry[T]] = {}
        self.current_plugin = "<direct>"

    def add(self, name: str, item: T) -> None:
        """Register `item` under `name`; a name may be registered once per run."""
        self._entries[name] = Entry(self._checked(name), self.current_plugin, item=item)

    def add_lazy(self, name: str, target: str, doc: str = "") -> None:
        """Register the object at `target` ("package.module:attribute") under `name`
        without importing it: the import happens on first `registry[name]`. `doc` is the
        line `trrg-nodes` shows for it meanwhile."""
        if not isinstance(target, str) or not _TARGET.match(target):
            raise ValueError(
                f"{self.kind} '{name}': target {target!r} must be 'package.module:attribute'"
            )
        self._entries[name] = Entry(self._checked(name), self.current_plugin, target, doc)

    def _checked(self, name: str) -> str:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind} names must be non-empty strings, got {name!r}")
        if name in self._entries:
            first = self._entries[name].plugin
            raise DuplicateNameError(
                f"{self.kind} '{name}' is registered by both plugin '{first}'"
                f" and plugin '{self.current_plugin}'"
            )
        return name

    def __getitem__(self, name: str) -> T:
        return self._entries[name].item

    def get(self, name: str, default: Any = None) -> T | Any:
        entry = self._entries.get(name)
        return entry.item if entry else default

    def __contains__(self, name: object) -> bool:
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        return iter(sorted(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def names(self) -> list[str]:
        return sorted(self._entries)

    def entry(self, name: str) -> Entry[T]:
        return self._entries[name]

    def entries(self) -> list[Entry[T]]:
        return [self._entries[n] for n in self.names()]


class NodeRegistry(Registry[type]):
    """Node types: `add(cls)` takes the name from the class's `type_name`."""

    def __init__(self) -> None:
        super().__init__("node type")

    def add(self, cls: type, name: str | None = None) -> None:  # type: ignore[override]
        from trrg_bt.tree.node import Action
        from trrg_bt.tree.params import param_specs

        if not (isinstance(cls, type) and issubclass(cls, Action)):
            raise TypeError(
                f"plugin '{self.current_plugin}' registered {cls!r} as a node type;"
                " node types subclass trrg_bt.tree.node.Action"
            )
        from trrg_bt.tree.control import control_types

        type_name = name or cls.type_name
        if not type_name or not _PLAIN_NAME.match(type_name):
            raise ValueError(
                f"{cls.__qualname__}: type_name {type_name!r} must be a plain name"
                " (a letter or _, then letters, digits or _)"
            )
        if type_name in control_types() or type_name == "subtree":
            raise ValueError(f"{cls.__qualname__}: '{type_name}' is a core node type")
        param_specs(cls.Params)  # a bad declaration fails here, naming the class
        super().add(type_name, cls)

    def add_lazy(self, name: str, target: str, doc: str = "") -> None:
        raise TypeError(
            f"node type '{name}': node types are registered as classes (add), since"
            " validating a tree reads their Params"
        )


class SceneRegistry(Registry[Any]):
    """Scenes: several backends may each contribute a set-up for the same scene name.

    `add("card_deck", Scene(...))` from the mock and from the simulator plugin give one
    scene with both builders; the same scene and backend registered twice is an error.
    """

    def __init__(self) -> None:
        super().__init__("scene")
        self._builder_plugins: dict[tuple[str, str], str] = {}  # (scene, backend) -> plugin

    def add(self, name: str, item: Any) -> None:  # type: ignore[override]
        from trrg_bt.hal.scene import Scene

        if not isinstance(item, Scene):
            raise TypeError(f"plugin '{self.current_plugin}' registered {item!r} as a scene")
        existing = self._entries.get(name)
        clash = sorted(set(existing.item.builders) & set(item.builders)) if existing else []
        if clash:
            raise DuplicateNameError(
                f"scene '{name}' for backend '{clash[0]}' is registered by both plugin"
                f" '{self._builder_plugins[name, clash[0]]}' and plugin '{self.current_plugin}'"
            )
        for backend in item.builders:
            self._builder_plugins[name, backend] = self.current_plugin
        if existing is None:
            super().add(name, item)
            return
        merged = existing.item.with_builders(item.builders)
        plugins = f"{existing.plugin}, {self.current_plugin}"
        self._entries[name] = Entry(name, plugins, item=merged)

    def add_lazy(self, name: str, target: str, doc: str = "") -> None:
        raise TypeError(f"scene '{name}': scenes are registered as Scene objects (add)")


class ControllerRegistry(Registry[Any]):
    """Controllers: `add` as any registry, and `replace` to put one in place of another
    plugin's (a lab's contact kinematics for its own rollers).

    The replacement wins whichever plugin loads first, so it does not hang on the order of
    the entry points; two plugins replacing one name is an error that names both, as two
    adding it is. Replacing a name no plugin adds just registers it.
    """

    def __init__(self) -> None:
        super().__init__("controller")
        self._replacements: dict[str, Entry[Any]] = {}
        self._replaced: dict[str, Entry[Any]] = {}  # name -> the add a replacement wins over

    def replace(self, name: str, item: Any) -> None:
        """Register `item` under `name` in place of what another plugin adds there."""
        self._replace(Entry(self._replaceable(name), self.current_plugin, item=item))

    def replace_lazy(self, name: str, target: str, doc: str = "") -> None:
        """`replace`, with the object imported on first use as in `add_lazy`."""
        if not isinstance(target, str) or not _TARGET.match(target):
            raise ValueError(
                f"{self.kind} '{name}': target {target!r} must be 'package.module:attribute'"
            )
        self._replace(Entry(self._replaceable(name), self.current_plugin, target, doc))

    def replaced(self, name: str) -> Entry[Any] | None:
        """What the controller under `name` replaced (None: it replaced nothing)."""
        return self._replaced.get(name)

    def add(self, name: str, item: Any) -> None:
        self._behind_replacement(name, lambda: super(ControllerRegistry, self).add(name, item))

    def add_lazy(self, name: str, target: str, doc: str = "") -> None:
        self._behind_replacement(
            name, lambda: super(ControllerRegistry, self).add_lazy(name, target, doc)
        )

    def _replaceable(self, name: str) -> str:
        if not isinstance(name, str) or not name:
            raise ValueError(f"{self.kind} names must be non-empty strings, got {name!r}")
        if name in self._replacements:
            raise DuplicateNameError(
                f"{self.kind} '{name}' is replaced by both plugin"
                f" '{self._replacements[name].plugin}' and plugin '{self.current_plugin}'"
            )
        return name

    def _replace(self, entry: Entry[Any]) -> None:
        added = self._entries.get(entry.name)
        if added is not None:
            self._replaced[entry.name] = added
        self._replacements[entry.name] = self._entries[entry.name] = entry

    def _behind_replacement(self, name: str, register: Callable[[], None]) -> None:
        """Add as usual; under a name already replaced, the add goes behind the replacement
        (a second add of it is still a duplicate)."""
        replacement = self._replacements.get(name)
        if replacement is None:
            register()
            return
        aside = self._replaced.get(name)
        if aside is None:
            del self._entries[name]
        else:
            self._entries[name] = aside
        try:
            register()
            self._replaced[name] = self._entries[name]
        finally:
            self._entries[name] = replacement


class ExperimentRegistry(Registry[Any]):
    """Experiments: names are what users type after `trrg-experiment`, so lower-case words
    joined by hyphens (`roll-vs-regrasp`)."""

    def __init__(self) -> None:
        super().__init__("experiment")

    def _checked(self, name: str) -> str:
        if isinstance(name, str) and name and not _EXPERIMENT_NAME.match(name):
            raise ValueError(
                f"experiment {name!r}: names are lower-case words joined by hyphens,"
                " such as 'roll-vs-regrasp'"
            )
        return super()._checked(name)
