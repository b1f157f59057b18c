"""A composed config as the library's dataclasses, refused (ConfigError) before any work is done."""

from __future__ import annotations

import dataclasses
import difflib

from hydra import compose, initialize_config_module
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from omegaconf.errors import MissingMandatoryValue

from hexdesign.errors import ConfigError
from hexdesign.validation import join, validate_tree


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


def unknown_setting(prefix: str, key: str, known, schema_name: str) -> ConfigError:
    """`<prefix.key>: no such setting (did you mean <nearest>?): <Schema> has ...`, for `+key=` and `key=` alike."""
    near = difflib.get_close_matches(key, sorted(known), n=1)
    return ConfigError(join(prefix, key), f"no such setting{f' (did you mean {join(prefix, near[0])}?)' if near else ''}: "
                                          f"{schema_name} has {', '.join(sorted(known))}")


def unknown_override(e: Exception) -> ConfigError | None:
    """Hydra's refusal of `field=value` for a field its config does not have ("Could not override 'x'. To append to
    your config use +x=..."), as the ConfigError `+field=value` gets; None for any other composition error."""
    cause = e.__cause__
    parent = getattr(cause, "parent_node", None)
    key = getattr(cause, "full_key", None)
    if not str(e).startswith("Could not override") or not isinstance(parent, DictConfig) or not key:
        return None
    schema = getattr(cause, "object_type", None)
    known = [str(k) for k in parent.keys() if k != "hydra"]
    prefix, _, leaf = str(key).rpartition(".")
    return unknown_setting(prefix, leaf, known, getattr(schema, "__name__", "the config"))


def device_fields(node, prefix: str = ""):
    """(dotted field, value) of every `device` setting in a tree of dataclasses."""
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            v, path = getattr(node, f.name), join(prefix, f.name)
            if f.name == "device" and isinstance(v, str):
                yield path, v
            else:
                yield from device_fields(v, path)
    elif isinstance(node, dict):
        for k, v in node.items():
            yield from device_fields(v, join(prefix, str(k)))


def checked_config(dcfg: DictConfig):
    """The app's config as dataclasses, refused (ConfigError) before any work: unknown keys, every device
    it names (can this machine run on it?), then every schema's own validate(). (The schemas live in the
    group schema/, so Hydra itself refuses a schema chosen as a design and never offers one.)"""
    from hexdesign.sim.devices import check_device

    refuse_unknown_keys(dcfg)
    node = dcfg
    if "hydra" in dcfg:
        node = dcfg.copy()
        with open_dict(node):
            del node["hydra"]
    try:
        cfg = OmegaConf.to_object(node)
    except MissingMandatoryValue as e:  # a field marked ??? in its config (play's policy, export's run, ...)
        key = e.full_key or str(e.key)
        raise ConfigError(key, f"is required: give {key}=<value> (`--help` says what it takes)") from None
    for path, device in device_fields(cfg):  # first: nothing else matters on a machine that cannot run
        check_device(path, device)
    validate_tree(cfg)
    return cfg


def app_config(app: str, overrides=()):
    """The checked config of an app (`evaluate`, `optimize`, `compare`, ...) with command-line style
    overrides, for calling the library's cores from Python: `evaluate_airframe(app_config("evaluate", [...]))`."""
    from hexdesign.options import CONF_MODULE

    if GlobalHydra.instance().is_initialized():
        return checked_config(compose(app, overrides=list(overrides)))
    with initialize_config_module(config_module=CONF_MODULE, version_base="1.3"):
        return checked_config(compose(app, overrides=list(overrides)))
