"""Launch the thrust allocator node of the rov_thrust_allocator package.

    ros2 launch rov_thrust_allocator thrust_allocator.launch.py \\
        vehicle:=bluerov2_heavy namespace:=rov1 method:=qp wrench_topic:=/controller/wrench

Arguments (all optional; `ros2 launch ... --show-args` lists them):

    vehicle               a shipped params file's name (bluerov2, bluerov2_heavy,
                          bluerov2_heavy_urdf, ukwial: the files in
                          share/rov_thrust_allocator/params/), or a path to a params file of
                          your own (anything with a '/' or ending in .yaml/.yml)
    namespace             the node's namespace (default: none, i.e. '/')
    node_name             the node's name (default thrust_allocator; empty: the executable's own)
    method                qp | wls | pseudoinverse | svd | walsh; empty (default): the params
                          file's method
    wrench_topic          where the node reads its wrench (remaps `wrench`); empty (default):
                          `wrench` in the node's namespace
    use_sim_time          true | false (default false)
    log_level             debug | info | warn | error | fatal (default info)
    urdf_file             a URDF to take the thruster geometry from (default empty); see below
    use_robot_description true | false (default false): take it from /robot_description; see below

The robot-description choice overrides the params file's: `urdf_file:=PATH` passes
`urdf_file` (absolute) and `use_robot_description: false`; `use_robot_description:=true` passes
`use_robot_description: true` and `urdf_file: ''`, so the geometry comes from the topic even
when the params file names a URDF. Both at once is an error, as it is for the node.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

PACKAGE = 'rov_thrust_allocator'
EXECUTABLE = 'thrust_allocator'

ARGUMENTS = [
    ('vehicle', 'bluerov2_heavy',
     "a shipped params file's name (bluerov2, bluerov2_heavy, bluerov2_heavy_urdf, ukwial) or a path to a params file"),
    ('namespace', '', "the node's namespace (empty: none)"),
    ('node_name', EXECUTABLE, "the node's name (empty: the executable's own, thrust_allocator)"),
    ('method', '', "allocation method: qp, wls, pseudoinverse, svd, walsh (empty: the params file's)"),
    ('wrench_topic', '', "topic the node reads its wrench from (empty: 'wrench' in its namespace)"),
    ('use_sim_time', 'false', 'use the /clock topic as time source (true or false)'),
    ('log_level', 'info', 'log level: debug, info, warn, error, fatal'),
    ('urdf_file', '', "path to a URDF with the thruster geometry (empty: the params file's choice)"),
    ('use_robot_description', 'false',
     "take the thruster geometry from the robot_description topic (true or false; false: the params file's choice)"),
]


def _flag(name, text):
    value = text.strip().lower()
    if value in ('true', '1', 'yes', 'on'):
        return True
    if value in ('false', '0', 'no', 'off', ''):
        return False
    raise RuntimeError(f"{name}:={text!r} is not true or false")


def params_file(vehicle, share):
    """The params file for `vehicle`: a path (it has a '/' or a .yaml/.yml ending) or the name
    of a file in <share>/params/."""
    params_dir = os.path.join(share, 'params')
    if os.sep in vehicle or '/' in vehicle or vehicle.endswith(('.yaml', '.yml')):
        path = os.path.abspath(os.path.expanduser(vehicle))
    else:
        path = os.path.join(params_dir, vehicle + '.yaml')
    if not os.path.isfile(path):
        try:
            shipped = sorted(f[:-len('.yaml')] for f in os.listdir(params_dir) if f.endswith('.yaml'))
        except OSError:
            shipped = []
        raise RuntimeError(
            f"vehicle:={vehicle}: no params file {path} (shipped vehicles: "
            f"{', '.join(shipped) or 'none found in ' + params_dir}; or give the path of a .yaml file)")
    return path


def _node(context, *args, **kwargs):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    share = FindPackageShare(PACKAGE).perform(context)

    parameters = [params_file(arg['vehicle'], share)]
    overrides = {'use_sim_time': _flag('use_sim_time', arg['use_sim_time'])}
    if arg['method']:
        overrides['method'] = arg['method']
    urdf_file = arg['urdf_file']
    use_robot_description = _flag('use_robot_description', arg['use_robot_description'])
    if urdf_file and use_robot_description:
        raise RuntimeError('urdf_file and use_robot_description:=true are two geometry sources; give one')
    if urdf_file:
        overrides['urdf_file'] = os.path.abspath(os.path.expanduser(urdf_file))
        overrides['use_robot_description'] = False
    elif use_robot_description:
        overrides['use_robot_description'] = True
        overrides['urdf_file'] = ''
    parameters.append(overrides)

    remappings = [('wrench', arg['wrench_topic'])] if arg['wrench_topic'] else []
    return [Node(
        package=PACKAGE,
        executable=EXECUTABLE,
        name=arg['node_name'] or None,
        namespace=arg['namespace'] or None,
        parameters=parameters,
        remappings=remappings,
        ros_arguments=['--log-level', arg['log_level']],
        output='screen',
    )]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=description)
         for name, default, description in ARGUMENTS]
        + [OpaqueFunction(function=_node)])
