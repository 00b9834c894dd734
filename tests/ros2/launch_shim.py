"""Run launch/thrust_allocator.launch.py without ROS, and turn launch_ros `Node` actions into
the command line and parameter files launch_ros would give the process.

launch and launch_ros are not on PyPI, so the tests cannot use them. This module has two parts:

* a stand-in for the few launch / launch_ros names the launch file imports (LaunchDescription,
  DeclareLaunchArgument, LaunchConfiguration, OpaqueFunction, launch.logging, Node,
  FindPackageShare), enough to evaluate it with given `name:=value` arguments;
* `render()`, which builds the argv of a `Node` as launch_ros 0.28 does
  (launch_ros/actions/node.py: `Node.__init__`, `_perform_substitutions`,
  `_create_params_file_from_dict`, `_get_parameter_rule`; launch_ros/utilities:
  `normalize_parameter_dict`, `evaluate_parameter_dict`, `prefix_namespace`,
  `make_namespace_absolute`), for plain Python values (strings, numbers, bools, lists, dicts,
  paths, `Param`), which is what the launch file passes once its OpaqueFunction has run:

      exe [arguments...] [--ros-args ros_arguments...] --ros-args [-r __node:=NAME]
          [-r __ns:=/NS] [--params-file FILE | -p 'name:=<yaml.dump(value)>']... [-r from:=to]...

  A parameters dict becomes a file made by NamedTemporaryFile(mode='w', prefix='launch_params_')
  (mode 0600), written with yaml.dump(default_flow_style=False), keyed by the node's full name
  when both name and namespace are given and `/**` otherwise; nested dicts are flattened to
  dotted names and lists become tuples (so yaml.dump tags them `!!python/tuple`).
"""

from __future__ import annotations

import importlib.util
import logging
import os
import sys
import types
from pathlib import Path
from tempfile import NamedTemporaryFile

import yaml

UNSPECIFIED_NODE_NAME = '<node_name_unspecified>'
UNSPECIFIED_NODE_NAMESPACE = '<node_namespace_unspecified>'


# --------------------------------------------------------------------- the stand-ins
class LaunchContext:
    def __init__(self, configurations: dict, share: str):
        self.launch_configurations = dict(configurations)
        self.share = share


class LaunchDescription:
    def __init__(self, entities=()):
        self.entities = list(entities)


class DeclareLaunchArgument:
    def __init__(self, name, default_value=None, description='', choices=None, **_):
        self.name, self.default_value, self.description, self.choices = name, default_value, description, choices


class LaunchConfiguration:
    def __init__(self, variable_name, default=None):
        self.name, self.default = variable_name, default

    def perform(self, context: LaunchContext) -> str:
        if self.name in context.launch_configurations:
            return context.launch_configurations[self.name]
        if self.default is not None:
            return self.default
        raise KeyError(f"launch configuration {self.name!r} does not exist")


class OpaqueFunction:
    def __init__(self, *, function, args=None, kwargs=None):
        self.function, self.args, self.kwargs = function, args or [], kwargs or {}


class FindPackageShare:
    def __init__(self, package):
        self.package = package

    def perform(self, context: LaunchContext) -> str:
        return context.share


class Node:
    """Records its keyword arguments (launch_ros.actions.Node's signature)."""

    def __init__(self, *, executable, package=None, name=None, namespace=None, exec_name=None,
                 parameters=None, remappings=None, ros_arguments=None, arguments=None, **kwargs):
        self.executable, self.package, self.name, self.namespace = executable, package, name, namespace
        self.parameters = parameters
        self.remappings = remappings
        self.ros_arguments = ros_arguments
        self.arguments = arguments
        self.kwargs = kwargs


class Param:
    """launch_ros.descriptions.Parameter(name, value): passed as `-p name:=<yaml.dump(value)>`."""

    def __init__(self, name, value):
        self.name, self.value = name, value


def _modules() -> dict:
    def module(name, **attrs):
        m = types.ModuleType(name)
        m.__dict__.update(attrs)
        return m

    launch_logging = module('launch.logging', get_logger=lambda name=None: logging.getLogger(name))
    launch = module('launch', LaunchDescription=LaunchDescription, LaunchContext=LaunchContext,
                    logging=launch_logging)
    launch.actions = module('launch.actions', DeclareLaunchArgument=DeclareLaunchArgument,
                            OpaqueFunction=OpaqueFunction)
    launch.substitutions = module('launch.substitutions', LaunchConfiguration=LaunchConfiguration)
    launch_ros = module('launch_ros')
    launch_ros.actions = module('launch_ros.actions', Node=Node)
    launch_ros.substitutions = module('launch_ros.substitutions', FindPackageShare=FindPackageShare)
    return {m.__name__: m for m in (launch, launch.actions, launch.substitutions, launch_logging,
                                    launch_ros, launch_ros.actions, launch_ros.substitutions)}


def load(launch_file: Path):
    """Imports a launch file against the stand-ins (restoring sys.modules afterwards)."""
    fakes = _modules()
    saved = {k: sys.modules.get(k) for k in fakes}
    sys.modules.update(fakes)
    try:
        spec = importlib.util.spec_from_file_location(f"launch_file_{abs(hash(str(launch_file)))}", launch_file)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def declared_arguments(launch_file: Path) -> dict:
    """{name: DeclareLaunchArgument} of the launch file's description."""
    ld = load(launch_file).generate_launch_description()
    return {e.name: e for e in ld.entities if isinstance(e, DeclareLaunchArgument)}


def evaluate(launch_file: Path, arguments: dict, share) -> list:
    """The Node actions of the launch file, as `ros2 launch FILE name:=value...` would create
    them (with `share` as the package's share directory)."""
    ld = load(launch_file).generate_launch_description()
    declared = {e.name: e for e in ld.entities if isinstance(e, DeclareLaunchArgument)}
    unknown = set(arguments) - set(declared)
    assert not unknown, f"not declared by {launch_file.name}: {sorted(unknown)}"
    configs = {name: d.default_value for name, d in declared.items() if d.default_value is not None}
    configs.update(arguments)
    context = LaunchContext(configs, str(share))
    nodes = []
    for e in ld.entities:
        if isinstance(e, OpaqueFunction):
            nodes += [n for n in (e.function(context, *e.args, **e.kwargs) or []) if isinstance(n, Node)]
        elif isinstance(e, Node):
            nodes.append(e)
    return nodes


# --------------------------------------------------------------- launch_ros's command line
def prefix_namespace(base_ns, ns):
    if base_ns is None and ns is None:
        return None
    if ns is None:
        combined = base_ns
    elif not base_ns or ns.startswith('/'):
        combined = ns
    else:
        combined = ('' if base_ns == '/' else base_ns) + '/' + ns
    return combined if combined == '/' else combined.rstrip('/')


def make_namespace_absolute(ns):
    if ns is None:
        return None
    return ns if ns.startswith('/') else '/' + ns


def _normalize_array(value):
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return tuple(float(v) for v in value) if any(isinstance(v, float) for v in value) \
            else tuple(int(v) for v in value)
    if all(isinstance(v, bool) for v in value) or all(isinstance(v, str) for v in value):
        return tuple(value)
    return tuple(str(v) for v in value)


def normalize_parameter_dict(params: dict, prefix: str = '') -> dict:
    """Nested dicts flattened to dotted names; str values round-tripped through YAML; lists
    made uniform tuples (launch_ros normalize_parameter_dict + evaluate_parameter_dict)."""
    out = {}
    for name, value in params.items():
        full = f"{prefix}.{name}" if prefix else str(name)
        if isinstance(value, dict):
            out.update(normalize_parameter_dict(value, full))
        elif isinstance(value, str):
            out[full] = yaml.safe_load(yaml.dump(value) or "''")
        elif isinstance(value, (bool, int, float, bytes)):
            out[full] = value
        elif isinstance(value, (list, tuple)):
            out[full] = _normalize_array(value)
        else:
            raise TypeError(f"unexpected type for parameter {full}: {value!r}")
    return out


def params_file_from_dict(params: dict, node_name: str, fully_specified: bool, tmp_dir=None) -> str:
    with NamedTemporaryFile(mode='w', prefix='launch_params_', delete=False, dir=tmp_dir) as h:
        yaml.dump({node_name if fully_specified else '/**': {'ros__parameters': params}}, h,
                  default_flow_style=False)
        return h.name


def render(node: Node, exe, tmp_dir=None) -> list:
    """argv of the process launch_ros starts for `node` (exe in place of the package lookup)."""
    cmd = [str(exe)]
    cmd += [str(a) for a in (node.arguments or [])]
    if node.ros_arguments is not None:
        cmd += ['--ros-args'] + [str(a) for a in node.ros_arguments]
    cmd += ['--ros-args']
    expanded_name = UNSPECIFIED_NODE_NAME
    if node.name is not None:
        expanded_name = node.name
        cmd += ['-r', f'__node:={expanded_name}']
    expanded_ns = UNSPECIFIED_NODE_NAMESPACE
    ns = make_namespace_absolute(prefix_namespace(None, node.namespace))
    if ns is not None:
        expanded_ns = ns
        cmd += ['-r', f'__ns:={ns}']
    final_name = prefix_namespace(expanded_ns, expanded_name)
    fully_specified = all(k not in final_name for k in (UNSPECIFIED_NODE_NAME, UNSPECIFIED_NODE_NAMESPACE))
    for p in node.parameters or []:
        if isinstance(p, dict):
            cmd += ['--params-file', params_file_from_dict(normalize_parameter_dict(p), final_name,
                                                           fully_specified, tmp_dir)]
        elif isinstance(p, (str, os.PathLike)):
            cmd += ['--params-file', str(p)]
        elif isinstance(p, Param):
            cmd += ['-p', f'{p.name}:={yaml.dump(p.value)}']
        else:
            raise TypeError(f"unexpected parameters entry {p!r}")
    for src, dst in node.remappings or []:
        cmd += ['-r', f'{src}:={dst}']
    return cmd
