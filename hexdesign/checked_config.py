"""A composed config as the library's dataclasses, refused (ConfigError) before any work is done."""

from __future__ import annotations

import dataclasses
import difflib
import re
import typing
from pathlib import Path

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from omegaconf.errors import InterpolationResolutionError, MissingMandatoryValue, ValidationError

from hexdesign.errors import ConfigError, MissingSettingError
from hexdesign.validation import join, validate_tree


def field_name(key: str) -> str:
    """A Hydra override key as the refusals name a field: `optimizer.stages.0.budget` -> `optimizer.stages[0].budget`,
    without `+`/`~` (indexes_as_hydra_reads_them is the way back)."""
    return re.sub(r"\.(\d+)(?=\.|$)", r"[\1]", key.lstrip("+~"))


def refuse_unknown_keys(node, prefix: str = "") -> None:
    """Refuse keys a schema does not have (added with `+`): OmegaConf.to_object would keep them silently."""
    if isinstance(node, ListConfig):
        if not node._is_none() and not node._is_missing():
            for i in range(len(node)):
                refuse_unknown_keys(node._get_node(i), f"{prefix}[{i}]")
        return
    if not isinstance(node, DictConfig) or node._is_none() or node._is_missing():
        return
    schema = node._metadata.object_type
    known = {f.name for f in dataclasses.fields(schema)} if dataclasses.is_dataclass(schema) else None
    for key in node.keys():
        if not prefix and key == "hydra":
            continue
        path = join(prefix, str(key))
        if known is not None and key not in known:
            raise unknown_setting(prefix, str(key), known, schema.__name__)
        refuse_unknown_keys(node._get_node(key), path)


def _element_type(hint):
    """int or float for a `list[int]`/`List[float]` (optionally Optional) annotation, else None."""
    if typing.get_origin(hint) is typing.Union:
        hint = next((a for a in typing.get_args(hint) if a is not type(None)), None)
    if typing.get_origin(hint) in (list, tuple) and typing.get_args(hint)[:1] in ((int,), (float,)):
        return typing.get_args(hint)[0]
    return None


def refuse_containers_in_number_lists(node, prefix: str = "") -> None:
    """`design.xi=[[1],2]`: OmegaConf lets a list inside a list of numbers through (numpy then raises deep inside);
    refused as the element's ConfigError. Walks the dataclass tree by its annotations."""
    if isinstance(node, (list, tuple)):
        for i, v in enumerate(node):
            refuse_containers_in_number_lists(v, f"{prefix}[{i}]")
        return
    if isinstance(node, dict):
        for k, v in node.items():
            refuse_containers_in_number_lists(v, join(prefix, str(k)))
        return
    if not dataclasses.is_dataclass(node) or isinstance(node, type):
        return
    try:
        hints = typing.get_type_hints(type(node))
    except Exception:  # noqa: BLE001 - an annotation this module cannot resolve: its own validate() stands
        hints = {}
    for f in dataclasses.fields(node):
        value, path = getattr(node, f.name), join(prefix, f.name)
        kind = _element_type(hints.get(f.name))
        if kind is not None and isinstance(value, (list, tuple)):
            for i, v in enumerate(value):
                if isinstance(v, (list, tuple, dict)) or dataclasses.is_dataclass(v):
                    raise ConfigError(f"{path}[{i}]", f"must be {'an integer' if kind is int else 'a number'}, got {v!r}")
        else:
            refuse_containers_in_number_lists(value, path)


def unknown_setting(prefix: str, key: str, known, schema_name: str) -> ConfigError:
    """`<prefix.key>: no such setting (did you mean <nearest>?): <Schema> has ...`, for `+key=` and `key=` alike."""
    near = difflib.get_close_matches(key, sorted(known), n=1)
    return ConfigError(join(prefix, key), f"no such setting{f' (did you mean {join(prefix, near[0])}?)' if near else ''}: "
                                          f"{schema_name} has {', '.join(sorted(known))}")


def unknown_override(e: Exception, config_name: str | None = None) -> ConfigError | None:
    """Hydra's refusal of `field=value` for a field its config does not have ("Could not override 'x'. To append to
    your config use +x=..."), as the ConfigError `+field=value` gets; of a key inside a list entry
    (`optimizer.stages=[{..., bogus: 1}]`), naming the entry; of `group=option` for a group the app `config_name` does
    not use (Hydra suggests `+group=option`, which fails next), naming the groups it uses. None for any other error."""
    text = str(e)
    if not text.startswith("Could not override '"):
        return None
    overridden = field_name(text.split("'", 2)[1])  # as OmegaConf names keys
    if "No match in the defaults list" in text:
        from hexdesign.options import app_groups

        uses = f" (it uses {', '.join(app_groups(config_name))}; its --help lists their options)" if config_name else ""
        return ConfigError(overridden, f"hexdesign-{config_name or 'this app'} has no {overridden} group to choose an option of{uses}")
    cause = e.__cause__
    parent = getattr(cause, "parent_node", None)
    key = getattr(cause, "full_key", None)
    if not isinstance(parent, DictConfig) or not key:
        return None
    schema = getattr(cause, "object_type", None)
    known = [str(k) for k in parent.keys() if k != "hydra"]
    schema_name = schema.__name__ if dataclasses.is_dataclass(schema) else f"hexdesign-{config_name}'s config" if config_name else "the config"
    prefix, _, leaf = str(key).rpartition(".")
    if not overridden.startswith(str(key)) and not str(key).startswith(overridden) and "[" not in str(key):
        # a key of a value given whole (a list of stages): the key is relative to its entry
        prefix = entry_of(overridden, prefix, leaf, text.partition(f"use +{overridden}=")[2])
    elif not prefix:  # `sim.device=cpu` for hexdesign-compare, whose fields sit under compare.: name where it is
        under = [k for k in known if OmegaConf.select(parent, f"{k}.{overridden}", default=_ANY) is not _ANY]
        if under:
            return ConfigError(overridden, f"no such setting (did you mean {under[0]}.{overridden}?): {schema_name} has {', '.join(known)}")
    return unknown_setting(prefix, leaf, known, schema_name)


_ANY = object()  # entry_of: no value to match


def entry_of(overridden: str, prefix: str, leaf: str, given: str, bad=_ANY) -> str:
    """Where a key OmegaConf names relative to a list entry (`budget`) is, in a list given whole on the command line
    (`optimizer.stages=[...]`): `optimizer.stages[1]` (the first entry with the key, or with `bad` as its value)."""
    where = join(overridden, prefix) if prefix else overridden
    try:  # Hydra's own reading of the value (a sweep's job re-serialises it without spaces; YAML would read `x:1` apart)
        from hydra.core.override_parser.overrides_parser import OverridesParser

        entries = OverridesParser.create().parse_override(f"v={given}").value()
    except Exception:  # noqa: BLE001 - the entry's index is a courtesy
        return where
    if not isinstance(entries, list):
        return where
    field, _, element = leaf.partition("[")  # `r_m[1]`: an element of a list inside the entry
    having = [i for i, v in enumerate(entries) if isinstance(v, dict) and field in v]

    def holds_bad(value) -> bool:
        if element and isinstance(value, list):
            at = int(element.split("]")[0]) if element.split("]")[0].isdigit() else -1
            return 0 <= at < len(value) and str(value[at]) == str(bad)
        return str(value) == str(bad)

    index = next((i for i in having if bad is not _ANY and holds_bad(entries[i][field])), having[0] if having else None)
    return f"{where}[{index}]" if index is not None else where


def _as_typed(given: str, leaf: str, bad) -> str:
    """A value inside a list given whole as the user typed it (`budget: 1e3`, which Hydra read as 1000.0): the one
    token after `leaf:` in `given` that Hydra reads as `bad`; str(bad) where there is not exactly one."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    field = re.escape(leaf.split("[")[0])
    typed = set()
    for token in re.findall(rf"(?:^|[{{,\s]){field}\s*:\s*([^,{{}}\[\]\s]+)", given):
        try:
            if str(OverridesParser.create().parse_override(f"v={token}").value()) == str(bad):
                typed.add(token)
        except Exception:  # noqa: BLE001 - a token Hydra cannot read alone is not the one it read
            continue
    return typed.pop() if len(typed) == 1 else str(bad)


_EXPECTS = (("could not be converted to Float", "a number"), ("could not be converted to Integer", "an integer"),
            ("is not a valid bool", "true or false"), ("is not a ListConfig", "a list"), ("is not a DictConfig", "a mapping"),
            ("could not be converted to String", "a string"), ("Cannot convert '", "a string"),
            ("is not a subclass of", "a mapping"))  # a scalar for a schema's node (NoneType is _NULL's, checked first)
_NULL = ("is not Optional", "NoneType is not a subclass", "Incompatible value 'None'")


def mistyped_override(e: Exception) -> ConfigError | None:
    """Hydra's refusal of a value of the wrong type (`stop_after_s=abc`, `optimizer.batch_size=1.5`: "Error merging
    override ..." over OmegaConf's "Value 'abc' of type 'str' could not be converted to Float" and two lines naming the
    key and schema) as one ConfigError naming the field, what it takes and the value given. None for any other error."""
    text, cause = str(e), e.__cause__
    if not text.startswith("Error merging override ") or not getattr(cause, "full_key", None):
        return None
    reason = str(getattr(cause, "msg", cause)).splitlines()[0].strip()
    overridden, _, given = text.removeprefix("Error merging override ").partition("=")
    overridden, key, bad = field_name(overridden), str(cause.full_key), getattr(cause, "value", None)
    parent = getattr(cause, "parent_node", None)
    beyond = re.fullmatch(r"(.*)\[(\d+)\]", key)
    if beyond and isinstance(parent, ListConfig) and overridden.startswith(key) and int(beyond.group(2)) >= len(parent):
        return ConfigError(key, f"no such element: {beyond.group(1)} has {len(parent)} (from [0] to [{len(parent) - 1}])")
    if not key.startswith(overridden):  # a key inside an entry of a list given whole (`optimizer.stages=[{.., budget: x}]`)
        prefix, _, leaf = key.rpartition(".")
        key = join(entry_of(overridden, prefix, leaf, given, bad), leaf)
    whole = key == overridden  # the override's own value, else an element's or an entry's (`[1,a]`: 'a')
    shown = repr(given) if whole else repr("null" if bad is None else _as_typed(given, key.rpartition(".")[2], bad))
    if any(marker in reason for marker in _NULL):
        return ConfigError(key, f"must not be null, got {shown}")
    if "Cannot merge DictConfig with ListConfig" in reason:  # a list given where a mapping is, or the reverse
        return ConfigError(key, f"must be {'a mapping' if given.lstrip().startswith('[') else 'a list'}, got {given!r}")
    expects = next((what for marker, what in _EXPECTS if marker in reason), None)
    if expects is None:  # another OmegaConf refusal (an enum's value, a read-only node): its own first line
        return ConfigError(key, f"{reason.rstrip('.')}, got {shown}")
    return ConfigError(key, f"must be {expects}, got {shown}")


def group_schemas(group: str) -> dict[str, type]:
    """The schemas stored under schema/<group> (the library's and plugins'), by name: what an option of the group
    may extend."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    try:
        names = sorted(n.removesuffix(".yaml") for n in store.list(f"schema/{group}"))
    except OSError:
        return {}
    return {n: store.load(f"schema/{group}/{n}.yaml").node._metadata.object_type for n in names}


def check_option_schema(group: str, value, option: str) -> None:
    """An option of `group` (an app's `design: Any`, a comparison's baselines) must be one of the group's schemas: a
    YAML without its `defaults: [/schema/<group>/...@_here_, _self_]` line composes as a plain mapping, one that
    extends another group's schema as that schema, and the app then failed on it with an AttributeError."""
    schemas = group_schemas(group)
    if not schemas or (dataclasses.is_dataclass(value) and isinstance(value, tuple(schemas.values()))):
        return
    if isinstance(value, dict) or dataclasses.is_dataclass(value):
        what = "names no schema" if isinstance(value, dict) else f"extends {type(value).__name__}, not a {group} schema"
        raise ConfigError(group, f"the {group} option '{option}' {what}: its YAML needs `defaults: "
                                 f"[/schema/{group}/<schema>@_here_, _self_]` first, <schema> one of {', '.join(schemas)}")


def refuse_options_without_schema(cfg, dcfg: DictConfig) -> None:
    """check_option_schema for each field of the app that takes any schema (`design: Any`)."""
    hints = typing.get_type_hints(type(cfg)) if dataclasses.is_dataclass(cfg) else {}
    for f in dataclasses.fields(cfg) if dataclasses.is_dataclass(cfg) else ():
        value = getattr(cfg, f.name)
        if hints.get(f.name) is typing.Any and (isinstance(value, dict) or dataclasses.is_dataclass(value)):
            option = OmegaConf.select(dcfg, f"hydra.runtime.choices.{f.name}", default=None) or \
                (value.get("name") if isinstance(value, dict) else getattr(value, "name", None)) or "?"
            check_option_schema(f.name, value, option)


def _file_in(source, relative: str) -> str | None:
    """The file `relative` of a config source of Hydra's search path (hydra.runtime.config_sources), resolved (one
    folder named twice, as a plugin's pkg:// and a file:// path, is one file); None where it has none."""
    try:
        if source.schema == "file":
            f = Path(source.path) / relative
        elif source.schema == "pkg":
            from importlib import resources

            f = resources.files(source.path).joinpath(relative)
        else:
            return None
        return str(Path(str(f)).resolve()) if f.is_file() else None
    except Exception:  # noqa: BLE001 - a package that cannot be read holds nothing Hydra could use either
        return None


def refuse_shadowed_options(dcfg: DictConfig) -> None:
    """A chosen option that two folders of the search path hold (a lab's `design/planar.yaml` beside the shipped one):
    Hydra reads the first only, so the later file, the user's edits, never reached the run and nothing said so."""
    sources = OmegaConf.select(dcfg, "hydra.runtime.config_sources", default=None) or []
    choices = OmegaConf.select(dcfg, "hydra.runtime.choices", default=None) or {}
    for group, option in choices.items():
        if option is None or str(group).startswith("hydra/"):
            continue
        relative = f"{group}/{option}.yaml"
        holders, files = [], set()
        for src in sources:
            f = _file_in(src, relative)
            if f is not None and f not in files:
                holders.append(src)
                files.add(f)
        if len(holders) > 1:
            first, later = (f"{src.schema}://{src.path}" for src in holders[:2])
            unused = f"{holders[1].path}/{relative}" if holders[1].schema == "file" else f"{later}/{relative}"
            raise ConfigError(str(group).replace("/", "."), f"the option '{option}' is in {first} and in {later}: Hydra reads only "
                                                            f"the first, so {unused} is never used; give it a name of its own "
                                                            f"(e.g. {option}_mine)")


def refuse_numbers_for_bools(dcfg: DictConfig, overrides) -> None:
    """`optimizer.feasible_only=2`: OmegaConf turns any number into a bool (2 -> true); a number other than 0 or 1
    given for a true/false field on the command line, alone or inside a value given whole, is refused instead."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides([str(o) for o in overrides])
    except Exception:  # noqa: BLE001 - Hydra itself refused the overrides before this could run
        return
    for o in parsed:
        if o.is_delete() or o.is_sweep_override():
            continue
        key = field_name(o.key_or_group)
        parent_key, _, leaf = o.key_or_group.rpartition(".")
        parent = OmegaConf.select(dcfg, parent_key, default=None, throw_on_resolution_failure=False) if parent_key else dcfg
        _number_for_bool(key, o.value(), _child(parent, leaf))


def _child(node, key):
    """The node under `key` of a DictConfig (or ListConfig, key an index), None where there is none."""
    if isinstance(node, DictConfig) and key in node:
        return node._get_node(key)
    if isinstance(node, ListConfig) and str(key).isdigit() and int(key) < len(node):
        return node._get_node(int(key))
    return None


def _number_for_bool(path: str, given, node, set_here=frozenset()) -> None:
    """Refuse a number other than 0/1 in `given` where `node` (the composed config) is a bool field; paths in
    `set_here` are skipped (a file's value the command line replaces)."""
    from omegaconf.nodes import BooleanNode

    if path in set_here:
        return
    if isinstance(given, dict):
        for k, v in given.items():
            _number_for_bool(join(path, str(k)), v, _child(node, k), set_here)
    elif isinstance(given, list):
        for i, v in enumerate(given):
            _number_for_bool(f"{path}[{i}]", v, _child(node, str(i)), set_here)
    elif isinstance(node, BooleanNode) and isinstance(given, (int, float)) and not isinstance(given, bool) and given not in (0, 1):
        raise ConfigError(path, f"must be true or false, got {given!r}")  # a field typed bool: OmegaConf took 2 as true


def refuse_numbers_for_bools_in_files(dcfg: DictConfig, config_name: str | None, overrides) -> None:
    """`feasible_only: 2` in a config file: the number merged into the bool field as true (refuse_numbers_for_bools
    for the command line). Each file of the composition (Hydra's defaults list) is read raw and walked beside the
    composed config. A courtesy check: where Hydra cannot list the files, nothing is refused."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.types import RunMode

    if not config_name or not GlobalHydra.instance().is_initialized():
        return
    loader, overrides = GlobalHydra.instance().config_loader(), [str(o) for o in overrides]
    set_here = {field_name(o.split("=", 1)[0]) for o in overrides if "=" in o}  # the command line's wins
    shipped = ("hydra", "main", "schema")  # the package's files: tests/test_compose_all.py checks them
    users = [e for e in loader.get_search_path().get_path() if e.provider not in shipped]
    if not users and not any(o.lstrip("+").startswith("hydra.searchpath=") for o in overrides):
        return  # no folder of the user's, plugins' or a lab's on the search path: nothing to read (a third of a second)
    try:
        defaults = loader.compute_defaults_list(config_name, overrides, RunMode.RUN).defaults
        repository = _repository(config_name, overrides)
    except Exception:  # noqa: BLE001 - composing already succeeded; the list is only needed for this check
        return
    set_here -= {d.config_path.rpartition("/")[0] for d in defaults if d.config_path}  # `optimizer=mine` chooses, sets nothing
    for d in defaults:
        if d.config_path is None or (d.package or "").startswith("hydra") or d.config_path.startswith("schema/"):
            continue
        try:
            raw = repository.load_config(d.config_path)
        except Exception:  # noqa: BLE001 - a structured config: dataclass defaults, never a number for a bool
            continue
        if raw is None or raw.provider in shipped or not isinstance(raw.config, DictConfig):
            continue
        node = dcfg if not d.package else OmegaConf.select(dcfg, d.package, default=None, throw_on_resolution_failure=False)
        given = OmegaConf.to_container(raw.config, resolve=False)
        given.pop("defaults", None)
        try:
            _number_for_bool(d.package or "", given, node, set_here)
        except ConfigError as e:
            raise ConfigError(e.field, f"{e.problem} (in {d.config_path}.yaml)") from None


def refused_in_file(e: Exception, config_name: str | None = None, overrides=()) -> ConfigError | None:
    """Hydra's refusal of a key or value inside a config file (`In 'task/mine': ConfigKeyError raised while composing
    config:` and four lines of OmegaConf's) as one ConfigError naming the field, the file and the nearest field."""
    text, cause = str(e), e.__context__
    m = re.match(r"In '([^']+)': (ConfigKeyError|ValidationError|ConfigAttributeError) raised while composing config", text)
    if m is None or cause is None:
        return None
    where, key, schema = f"{m.group(1)}.yaml", str(getattr(cause, "full_key", None) or getattr(cause, "key", None) or "?"), \
        getattr(cause, "object_type", None)
    if m.group(2) == "ValidationError":
        reason = str(getattr(cause, "msg", cause)).splitlines()[0].strip()
        expects = next((what for marker, what in _EXPECTS if marker in reason), None)
        value = getattr(cause, "value", None)
        key = _place_in_file(m.group(1), key, value, config_name, overrides) or key
        return ConfigError(key, f"must be {expects}, got {value!r} (in {where})" if expects else f"{reason.rstrip('.')} (in {where})")
    if not dataclasses.is_dataclass(schema):
        return None
    prefix, _, leaf = (_place_in_file(m.group(1), key, _ANY, config_name, overrides) or key).rpartition(".")
    err = unknown_setting(prefix, leaf, {f.name for f in dataclasses.fields(schema)}, schema.__name__)
    problem = err.problem.replace(": ", f" in {where}: ", 1) if err.problem.startswith("no such setting") else err.problem
    return ConfigError(err.field, problem)


def _repository(config_name: str | None, overrides):
    """Hydra's config repository of this composition: its search path, with the overrides' hydra.searchpath=[...]
    (Hydra adds that per composition). Needs an initialized GlobalHydra."""
    from hydra._internal.config_repository import ConfigRepository

    loader = GlobalHydra.instance().config_loader()
    searchpath = [str(o) for o in overrides if str(o).lstrip("+").startswith("hydra.searchpath=")]
    if searchpath and config_name:
        return loader._parse_overrides_and_create_caching_repo(config_name, searchpath)[1]
    return ConfigRepository(loader.get_search_path())


def _raw_file(config_path: str, config_name: str | None, overrides):
    """A config file as Hydra's repository reads it (no defaults merged, `.defaults_list` apart), on the search path
    of this composition (hydra.searchpath=[...] included); None where it cannot be read."""
    if not GlobalHydra.instance().is_initialized():
        return None
    try:
        return _repository(config_name, overrides).load_config(config_path)
    except Exception:  # noqa: BLE001 - what reads it is a courtesy
        return None


def _place_in_file(config_path: str, key: str, value=_ANY, config_name: str | None = None, overrides=()) -> str | None:
    """The whole field of `key` where OmegaConf names only its last part: a key of a list element (`budgt` in
    `stages: [{..., budgt: 10}]` is `optimizer.stages[1].budgt`), found in the raw file when it is there once
    (with `value`, when given)."""
    if "." in key or "[" in key:
        return None
    raw = _raw_file(config_path, config_name, overrides)
    if raw is None or not isinstance(raw.config, DictConfig):
        return None
    package = raw.header.get("package")
    package = config_path.rpartition("/")[0].replace("/", ".") if package is None else "" if package == "_global_" else None
    if package is None:  # a package named in the file: where it lands depends on the defaults list
        return None

    def places(node, at):
        if isinstance(node, dict):
            for k, v in node.items():
                here = f"{at}.{k}" if at else str(k)
                yield from [here] if k == key and (value is _ANY or v == value) else []
                yield from places(v, here)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from places(v, f"{at}[{i}]")

    found = list(places(OmegaConf.to_container(raw.config, resolve=False), package))
    return found[0] if len(found) == 1 else None


def _chosen_file_asking(group: str, option: str, config_name: str | None, overrides) -> str | None:
    """The file chosen on the command line (`experiment=mine`) whose defaults list asks for `group: option`
    (`override /design: planr`): Hydra names only the app ("In 'optimize'"). None unless exactly one does."""
    given = [str(o).lstrip("+") for o in overrides if "=" in str(o) and not str(o).startswith(("-", "hydra", "+hydra", "~"))]
    if any(o.split("=", 1)[0].removeprefix("override ") == group for o in given):
        return None  # the command line asks for it itself
    asking = []
    for o in given:
        chosen_group, choice = o.split("=", 1)
        if "." in chosen_group or "," in choice:
            continue
        raw = _raw_file(f"{chosen_group}/{choice}", config_name, overrides)
        for d in getattr(raw, "defaults_list", None) or []:
            g = str(getattr(d, "group", None) or "")
            if getattr(d, "value", None) == option and (g.lstrip("/") == group or f"{chosen_group}/{g}" == group):
                asking.append(f"{chosen_group}/{choice}")
    return asking[0] if len(set(asking)) == 1 else None


def missing_option(e: Exception, config_name: str | None = None, overrides=()) -> ConfigError | None:
    """Hydra's refusal of an option that does not exist (`design=planr`: "Could not find 'design/planr'", the options
    one per line, then the search path) as one ConfigError with the nearest option and the others, and the file that
    asks for it where one does."""
    from hydra.errors import MissingConfigException

    if not isinstance(e, MissingConfigException) or "/" not in str(e.missing_cfg_file or ""):
        return None
    group, _, option = str(e.missing_cfg_file).rpartition("/")
    options = e.options
    if not options:  # named in a file's defaults list: Hydra lists none ("Could not load 'task/task_bb'")
        try:
            options = GlobalHydra.instance().config_loader().get_group_options(group)
        except Exception:  # noqa: BLE001 - the options are a courtesy
            options = []
    if not options:
        return None
    options = [o for o in options if not o.endswith("_schema")]
    near = difflib.get_close_matches(option, options, n=1)
    asked = re.match(r"In '([^']+/[^']+)'", str(e))  # named in a config file's defaults list, not on the command line
    asked = asked.group(1) if asked else _chosen_file_asking(group, option, config_name, overrides)  # or in an override
    return ConfigError(group.replace("/", "."), f"no option '{option}'{f' (did you mean {near[0]}?)' if near else ''}"
                                                f"{f' (asked for in {asked}.yaml)' if asked else ''}: the {group} "
                                                f"options are {', '.join(options)}")


def yaml_refusal(e: Exception, overrides=()) -> ConfigError:
    """A config file that is not YAML (`name: [bad`): PyYAML's traceback from inside Hydra's loader, which knows the
    line but not the file; the options chosen on the command line are named, one of them is the file."""
    mark = getattr(e, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    chosen = [str(o) for o in overrides if "=" in str(o) and not str(o).startswith(("-", "hydra", "+hydra")) and "." not in str(o).split("=")[0]]
    field = chosen[0].split("=")[0].lstrip("+") if len(chosen) == 1 else "config"
    return ConfigError(field, f"a config file is not valid YAML: {getattr(e, 'problem', None) or type(e).__name__}{where}"
                              f"{f' (the options chosen: {chr(32).join(chosen)})' if chosen else ''}")


def composition_refusal(e: Exception, config_name: str | None = None, overrides=()) -> ConfigError | None:
    """The ConfigError for Hydra's failure to compose (ConfigCompositionException) where it is the user's field or
    value: an unknown field or option, a mistyped value, in a config file too. None for the rest (Hydra's own message)."""
    return unknown_override(e, config_name) or mistyped_override(e) or refused_in_file(e, config_name, overrides) \
        or missing_option(e, config_name, overrides)


def named_fields(node, wanted, prefix: str = ""):
    """(dotted field, value) of every field of a tree of dataclasses (and dicts, lists of them) that `wanted(name, value)`."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        items = [(f.name, getattr(node, f.name)) for f in dataclasses.fields(node)]
    elif isinstance(node, dict):
        items = [(str(k), v) for k, v in node.items()]
    elif isinstance(node, list):
        items = [(f"[{i}]", v) for i, v in enumerate(node)]
        for name, v in items:
            yield from named_fields(v, wanted, f"{prefix}{name}")
        return
    else:
        return
    for name, v in items:
        path = join(prefix, name)
        if wanted(name, v):
            yield path, v
        else:
            yield from named_fields(v, wanted, path)


def device_fields(node, prefix: str = ""):
    """(dotted field, value) of every `device` setting in a tree of dataclasses."""
    return named_fields(node, lambda name, v: name == "device" and isinstance(v, str), prefix)


def seed_fields(node, prefix: str = ""):
    """(dotted field, value) of every random seed (`seed`, `*_seed`, not a count such as `envs_per_seed`) in a tree of dataclasses."""
    return named_fields(node, lambda name, v: (name == "seed" or (name.endswith("_seed") and not name.endswith("_per_seed")))
                        and not isinstance(v, (dict, list)), prefix)


def checked_config(dcfg: DictConfig, devices: bool = True, overrides=None, config_name: str | None = None):
    """The app's config as dataclasses, refused (ConfigError) before any work: unknown keys, every device
    it names (can this machine run on it?, unless not `devices`: a --help page), then every schema's own validate().
    `overrides`: the command line's (default: the config's hydra.overrides.task) and `config_name` the app's (default:
    hydra.job.config_name), for the checks OmegaConf's merge hides.
    (The schemas live in the
    group schema/, so Hydra itself refuses a schema chosen as a design and never offers one.)"""
    from hexdesign.sim.devices import check_device
    from hexdesign.validation import at_least, at_most

    refuse_unknown_keys(dcfg)
    given = list(overrides if overrides is not None else OmegaConf.select(dcfg, "hydra.overrides.task") or ())
    searchpath = [o for o in OmegaConf.select(dcfg, "hydra.overrides.hydra", default=None) or () if str(o).startswith("hydra.searchpath=")]
    refuse_numbers_for_bools(dcfg, given)
    refuse_numbers_for_bools_in_files(dcfg, config_name or OmegaConf.select(dcfg, "hydra.job.config_name", default=None),
                                      given + [o for o in searchpath if o not in given])
    node = dcfg
    if "hydra" in dcfg:
        node = dcfg.copy()
        with open_dict(node):
            del node["hydra"]
    try:
        cfg = OmegaConf.to_object(node)
    except MissingMandatoryValue as e:  # a field marked ??? in its config (play's policy, export's run, ...)
        key = e.full_key or str(e.key)
        raise MissingSettingError(key, f"is required: give {key}=<value> (`--help` says what it takes)") from None
    except (InterpolationResolutionError, ValidationError) as e:  # `stop_after_s=${oc.env:HOME}`: resolved only here
        reason = str(getattr(e, "msg", e)).splitlines()[0].strip().rstrip(".")
        raise ConfigError(str(e.full_key or e.key or "config"), f"its interpolation cannot be used: {reason}") from None
    refuse_options_without_schema(cfg, dcfg)
    refuse_shadowed_options(dcfg)
    refuse_containers_in_number_lists(cfg)
    for path, device in device_fields(cfg) if devices else ():  # first: nothing else matters on a machine that cannot run
        check_device(path, device)
    for path, seed in seed_fields(cfg):  # numpy, torch and warp take 32-bit seeds; a larger one is a traceback deep inside
        at_least(path, seed, 0)
        at_most(path, seed, (1 << 31) - 1, "a 32-bit seed")
    validate_tree(cfg)
    return cfg


_INDEXED_KEY = re.compile(r"^([+~]*)([A-Za-z_][\w.\[\]-]*\[\d+\][\w.\[\]-]*)(=|$)")


def indexes_as_hydra_reads_them(overrides) -> list[str]:
    """`optimizer.stages[0].budget=1`, as the refusals name a field, rewritten `optimizer.stages.0.budget=1` (Hydra's
    override grammar has no brackets in a key: its lexer's traceback). Values are left as given."""
    out = []
    for o in overrides:
        m = _INDEXED_KEY.match(str(o))
        out.append(o if m is None else m.group(1) + re.sub(r"\[(\d+)\]", r".\1", m.group(2)) + str(o)[len(m.group(1) + m.group(2)):])
    return out


def app_config(app: str, overrides=()):
    """The checked config of an app (`evaluate`, `optimize`, `compare`, ...) with command-line style
    overrides, for calling the library's cores from Python: `evaluate_airframe(app_config("evaluate", [...]))`."""
    from hydra.errors import ConfigCompositionException

    from hexdesign.options import CONF_MODULE

    overrides = indexes_as_hydra_reads_them(overrides)

    def composed():
        import yaml

        try:
            return compose(app, overrides=list(overrides))
        except yaml.YAMLError as e:
            raise yaml_refusal(e, overrides) from None
        except ConfigCompositionException as e:
            err = composition_refusal(e, app, overrides)
            if err is None:
                raise
            raise err from None

    if GlobalHydra.instance().is_initialized():
        return checked_config(composed(), overrides=overrides, config_name=app)
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return checked_config(composed(), overrides=overrides, config_name=app)
