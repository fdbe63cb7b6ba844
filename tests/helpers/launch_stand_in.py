"""A stand-in for launch / launch_ros, which are not on PyPI: the launch files run without them.

install(monkeypatch) puts recording classes in sys.modules in place of the modules the
workspace's launch files import; load(path) runs a file's generate_launch_description();
resolve(description, values) returns the nodes it starts for those argument values, as
`ros2 launch` would: each OpaqueFunction is called with them, and each included launch file is
loaded and resolved in turn with the arguments the include hands it over its own defaults.
Each node's `environment` is what the SetEnvironmentVariable actions before it set, the
including file's first (an included file starts from its includer's environment).
"""

import importlib.util
import pathlib
import sys
import types


class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(Recorded):
    pass


class OpaqueFunction(Recorded):
    pass


class IncludeLaunchDescription(Recorded):
    pass


class PythonLaunchDescriptionSource(Recorded):
    pass


class SetEnvironmentVariable(Recorded):
    pass


class Node(Recorded):
    environment = None


class LaunchDescription(Recorded):
    pass


def install(monkeypatch):
    """Replace launch, launch.actions, launch.launch_description_sources and launch_ros."""
    launch = types.ModuleType('launch')
    launch.LaunchDescription = LaunchDescription
    actions = types.ModuleType('launch.actions')
    actions.DeclareLaunchArgument = DeclareLaunchArgument
    actions.IncludeLaunchDescription = IncludeLaunchDescription
    actions.OpaqueFunction = OpaqueFunction
    actions.SetEnvironmentVariable = SetEnvironmentVariable
    sources = types.ModuleType('launch.launch_description_sources')
    sources.PythonLaunchDescriptionSource = PythonLaunchDescriptionSource
    launch.actions, launch.launch_description_sources = actions, sources
    launch_ros = types.ModuleType('launch_ros')
    ros_actions = types.ModuleType('launch_ros.actions')
    ros_actions.Node = Node
    launch_ros.actions = ros_actions
    for name, module in [('launch', launch), ('launch.actions', actions),
                         ('launch.launch_description_sources', sources),
                         ('launch_ros', launch_ros), ('launch_ros.actions', ros_actions)]:
        monkeypatch.setitem(sys.modules, name, module)


def load(path):
    """Run the launch file at path; return its LaunchDescription."""
    path = pathlib.Path(path)
    spec = importlib.util.spec_from_file_location(path.name.replace('.', '_'), path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.generate_launch_description()


class Context:
    def __init__(self, values):
        self.launch_configurations = values


def declared(description):
    """Return the description's DeclareLaunchArgument entities."""
    return [e for e in description.args[0] if isinstance(e, DeclareLaunchArgument)]


def defaults(description):
    return {e.args[0]: e.kwargs['default_value'] for e in declared(description)}


def resolve(description, values, environment=None):
    """Return the Nodes the description starts with these argument values, includes resolved.

    An included file must declare every argument handed to it, and a value must be one of
    its choices; an argument a launch file reads but never declares raises KeyError.
    """
    values = dict(defaults(description), **values)
    environment = dict(environment or {})
    nodes = []
    for entity in description.args[0]:
        found = entity.kwargs['function'](Context(values)) \
            if isinstance(entity, OpaqueFunction) else [entity]
        for action in found:
            if isinstance(action, SetEnvironmentVariable):
                environment[action.args[0]] = action.args[1]
            elif isinstance(action, IncludeLaunchDescription):
                nodes += _include(action, environment)
            elif isinstance(action, Node):
                action.environment = dict(environment)
                nodes.append(action)
    return nodes


def _include(action, environment):
    included = load(action.args[0].args[0])
    given = dict(action.kwargs.get('launch_arguments', []))
    arguments = {e.args[0]: e for e in declared(included)}
    assert set(given) <= set(arguments), f'not declared: {set(given) - set(arguments)}'
    for name, value in given.items():
        choices = arguments[name].kwargs.get('choices')
        assert choices is None or value in choices, (name, value, choices)
    return resolve(included, given, environment)
